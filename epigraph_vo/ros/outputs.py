"""What the front end publishes for each estimate: odometry, path, TF and, for a back end, the
keyframes.

Keyframe topics (all reliable; see the README's node section for how a back end reads them):

- ``keyframe/image`` (sensor_msgs/Image): the keyframe's image message as it arrived, so its
  stamp is the capture time;
- ``keyframe/odometry`` (nav_msgs/Odometry): the very message published on ``odom`` for that
  image. When bundle adjustment moves a keyframe it is published again with the same stamp and
  the refined pose, so a back end replaces the pose it holds for that stamp;
- ``keyframe/relative_pose`` (geometry_msgs/PoseWithCovarianceStamped): the new keyframe's pose
  in the previous keyframe's base frame with its 6x6 covariance; ``header.stamp`` is the
  *previous* keyframe's stamp, ``header.frame_id`` the child frame. It follows the
  ``keyframe/odometry`` of the new keyframe; the first keyframe of a trajectory (after a start,
  a reset, a loss or a stamp gap) has none, so the chain of edges breaks where tracking did.
"""
from __future__ import annotations

import collections
import copy

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import Image

from epigraph_vo.geometry import invert
from epigraph_vo.data.odometry_msg import odometry_fields, pose_fields, relative_pose_fields
from epigraph_vo.ros.conversions import fill_pose, odometry_msg, transform_msg
from epigraph_vo.ros.parameters import reliable_qos

TF_QOS_DEPTH = 100  # tf2_ros's DynamicBroadcasterQoS
KEYFRAMES_KEPT = 64  # keyframes whose odometry is kept for re-publication (>> any BA window)


class Outputs:
    """The publishers of one configured front end, and what publishing needs to remember: the last
    stamp (for the twist), the path, and the recent keyframes' messages."""

    def __init__(self, node, cfg, T_base_cam):
        ros = cfg.ros
        self.node, self.ros, self.T_base_cam = node, ros, T_base_cam
        self.odom_pub = node.create_publisher(Odometry, ros.odom_topic, reliable_qos())
        self.path_pub = node.create_publisher(Path, ros.path_topic, reliable_qos())
        self.kf_image_pub = node.create_publisher(Image, "keyframe/image", reliable_qos())
        self.kf_odom_pub = node.create_publisher(Odometry, "keyframe/odometry", reliable_qos())
        self.kf_rel_pub = node.create_publisher(PoseWithCovarianceStamped, "keyframe/relative_pose",
                                                reliable_qos())
        self.tf = make_tf_broadcaster(node) if ros.publish_tf else None
        self._publishers = [self.odom_pub, self.path_pub, self.kf_image_pub, self.kf_odom_pub, self.kf_rel_pub]
        self.reset()

    def reset(self) -> None:
        self._last_stamp: float | None = None
        self._path = Path()
        self._path.header.frame_id = self.ros.odom_frame
        self._keyframes: collections.OrderedDict[int, Odometry] = collections.OrderedDict()

    def publish(self, est, image) -> Odometry:
        """Publish everything for ``est``, the estimate of the message ``image``; returns its
        odometry message. Only ``image``'s header is read, except for a keyframe, whose
        sensor_msgs/Image is republished on ``keyframe/image``."""
        self._republish_refined(est.refined_keyframes)
        odom = odometry_msg(odometry_fields(est, self._last_stamp, self.T_base_cam), image.header.stamp,
                            self.ros.odom_frame, self.ros.child_frame)
        self._last_stamp = est.stamp
        self.odom_pub.publish(odom)
        self._publish_path(odom)
        if self.tf is not None:
            self.tf.sendTransform(transform_msg(odom))
        if est.is_keyframe:
            self._publish_keyframe(est, image, odom)
        return odom

    def destroy(self) -> None:
        for publisher in self._publishers + ([self.tf.publisher] if isinstance(self.tf, DirectTfBroadcaster) else []):
            self.node.destroy_publisher(publisher)

    # -- steps -----------------------------------------------------------------------------------

    def _publish_path(self, odom: Odometry) -> None:
        pose = PoseStamped()
        pose.header = odom.header
        pose.pose = odom.pose.pose
        self._path.header.stamp = odom.header.stamp
        self._path.poses.append(pose)
        if len(self._path.poses) > self.ros.path_max_length:
            del self._path.poses[: len(self._path.poses) - self.ros.path_max_length]
        self.path_pub.publish(self._path)

    def _publish_keyframe(self, est, image: Image, odom: Odometry) -> None:
        self.kf_image_pub.publish(image)
        self.kf_odom_pub.publish(odom)
        previous = self._keyframes.get(est.keyframe_id) if est.keyframe_id != est.frame_id else None
        self._keyframes[est.frame_id] = odom
        while len(self._keyframes) > KEYFRAMES_KEPT:
            self._keyframes.popitem(last=False)
        if previous is None or est.T_kf_cam is None:
            return
        rel = PoseWithCovarianceStamped()
        rel.header.stamp = previous.header.stamp  # the edge runs from this keyframe to the new one
        rel.header.frame_id = self.ros.child_frame
        pose, cov = relative_pose_fields(est.T_kf_cam, est.kf_covariance, self.T_base_cam)
        fill_pose(rel.pose.pose, pose)
        rel.pose.covariance = list(cov)
        self.kf_rel_pub.publish(rel)

    def _republish_refined(self, refined: dict) -> None:
        """Bundle adjustment moved these keyframes: their odometry again, same stamp, new pose."""
        for kf_id, T_odom_cam in sorted(refined.items()):
            original = self._keyframes.get(kf_id)
            if original is None:
                continue
            msg = copy.deepcopy(original)
            fill_pose(msg.pose.pose, pose_fields(self.T_base_cam @ T_odom_cam @ invert(self.T_base_cam)))
            self._keyframes[kf_id] = msg
            self.kf_odom_pub.publish(msg)


class DirectTfBroadcaster:
    """The one method of tf2_ros.TransformBroadcaster the node uses, over a plain /tf publisher
    (tf2_ros has no PyPI wheel; tf2_msgs is built from its .msg files by `make venv`)."""

    def __init__(self, node):
        from tf2_msgs.msg import TFMessage

        self._type = TFMessage
        self.publisher = node.create_publisher(TFMessage, "/tf", reliable_qos(TF_QOS_DEPTH))

    def sendTransform(self, transform) -> None:  # noqa: N802 - tf2_ros's name
        self.publisher.publish(self._type(transforms=[transform]))


def make_tf_broadcaster(node):
    """tf2_ros's broadcaster; else /tf published directly where only tf2_msgs exists; else None."""
    try:
        from tf2_ros import TransformBroadcaster
        return TransformBroadcaster(node)
    except ImportError:
        pass
    try:
        broadcaster = DirectTfBroadcaster(node)
    except ImportError:
        node.get_logger().warning("ros.publish_tf: neither tf2_ros nor tf2_msgs is installed: the odom -> "
                                  "base TF is not published (nav_msgs/Odometry still is)")
        return None
    node.get_logger().info("tf2_ros is not installed: publishing tf2_msgs/TFMessage on /tf directly")
    return broadcaster
