"""`vo_node`: the ROS 2 (Jazzy) front end of the odometry core.

Thin, as KISS-ICP's node: declare the parameters (one per config leaf, named by its dotted path),
build the core, convert each image, call the core, publish. Frames are handed to a worker thread
so the subscription callback never blocks the executor:

- ``ros.processing_policy: latest`` keeps only the newest unprocessed image (a live camera: stale
  frames are dropped under load);
- ``every_frame`` queues every image in order (bag evaluation).

Inputs: sensor_msgs/Image (mono8, bgr8, rgb8; sensor-data QoS) and sensor_msgs/CameraInfo.
Outputs: nav_msgs/Odometry on ``odom`` and nav_msgs/Path on ``path`` (reliable QoS), and the TF
``odom -> child_frame`` where tf2_ros is installed. Service: ``~/reset`` (std_srvs/Trigger).

With ``ba.enabled``, local bundle adjustment refines keyframes on a background thread. ``odom``
stays the real-time estimate: each image's pose is chained from the newest keyframe *as refined
so far*, so refinements enter the published odometry on the frames after they finish (a small
step in the pose, never in the stamps); past messages are not re-published.
"""
from __future__ import annotations

import threading

import numpy as np
import rclpy
from nav_msgs.msg import Odometry, Path
from geometry_msgs.msg import PoseStamped
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image
from std_srvs.srv import Trigger

from epigraph_vo import config as config_mod
from epigraph_vo.data.frame import Frame
from epigraph_vo.worker import Worker
from epigraph_vo.odometry.base_frame import camera_to_base, extrinsic_to_T, twist_from_delta
from epigraph_vo.data.image_msg import ImageMessageError, decode_image
from epigraph_vo.ros.conversions import camera_info_to_K, pose_to_msg, stamp_to_sec

WARN_PERIOD_S = 5.0  # throttle for repeated warnings
UNKNOWN_VARIANCE = 1e6  # twist variance when it cannot be computed (first frame)
EVERY_FRAME_QUEUE = 10000  # bound on queued images under every_frame (about 17 min at 10 Hz)


class VoNode(Node):
    def __init__(self, **kwargs):
        super().__init__("vo_node", **kwargs)
        self.cfg = self._declare_config()
        ros = self.cfg.ros
        self.T_base_cam = extrinsic_to_T(ros.base_to_camera)
        self._K: np.ndarray | None = None
        self._waiting_image: Image | None = None  # the newest image received before any K
        depth = 1 if ros.processing_policy == "latest" else EVERY_FRAME_QUEUE
        if ros.processing_policy not in ("latest", "every_frame"):
            raise config_mod.ConfigError(
                f"ros.processing_policy must be latest or every_frame, got '{ros.processing_policy}'")
        self._lock = threading.Lock()  # guards the core between the worker and ~/reset
        self._path = Path()
        self._path.header.frame_id = ros.odom_frame
        self._last_stamp: float | None = None
        self.n_processed = 0
        self.n_dropped = 0

        from epigraph_vo.odometry import VisualOdometry
        from epigraph_vo.odometry.local_mapping import LocalMapper
        # BA runs on its own thread, off the hot path; refinements reach the chain on later frames
        self.mapper = LocalMapper(self.cfg.ba, asynchronous=True) if self.cfg.ba.enabled else None
        self.vo = VisualOdometry(self.cfg, mapper=self.mapper)

        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                              history=HistoryPolicy.KEEP_LAST)
        self.odom_pub = self.create_publisher(Odometry, ros.odom_topic, reliable)
        self.path_pub = self.create_publisher(Path, ros.path_topic, reliable)
        self.create_subscription(Image, ros.image_topic, self._on_image, qos_profile_sensor_data)
        self.create_subscription(CameraInfo, ros.camera_info_topic, self._on_camera_info,
                                 qos_profile_sensor_data)
        self.create_service(Trigger, "~/reset", self._on_reset)
        if ros.speed_topic:  # wheel odometry or GNSS: the `external` scale policy's speed
            self.create_subscription(Odometry, ros.speed_topic, self._on_speed, 10)
        self.tf_broadcaster = self._make_tf_broadcaster() if ros.publish_tf else None
        self._worker = Worker("vo_worker", self._process, maxlen=depth)
        self.get_logger().info(
            f"vo_node: matcher={self.cfg.matcher.name} solver={self.cfg.solver.method} "
            f"policy={ros.processing_policy} image={ros.image_topic} -> {ros.odom_topic}")

    # -- parameters ----------------------------------------------------------------------------

    def _declare_config(self):
        """One ROS parameter per config leaf (``matcher.name``, ``graph.k``, ...), then the config."""
        defaults = config_mod.flatten(config_mod.Config())
        for name, value in defaults.items():
            self.declare_parameter(name, _ros_default(value))
        values = {}
        for name in defaults:
            value = self.get_parameter(name).value
            if value is not None:
                values[name] = list(value) if isinstance(defaults[name], list) else value
        return config_mod.from_dict(values)

    def _make_tf_broadcaster(self):
        """tf2_ros's broadcaster; else /tf published directly where only tf2_msgs exists; else None."""
        try:
            from tf2_ros import TransformBroadcaster
            return TransformBroadcaster(self)
        except ImportError:
            pass
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            self.get_logger().info("tf2_ros and tf2_msgs are not installed: the odom -> base TF is not "
                                   "published (nav_msgs/Odometry still is)")
            return None
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        publisher = self.create_publisher(TFMessage, "/tf", qos)
        self.get_logger().info("tf2_ros is not installed: publishing tf2_msgs/TFMessage on /tf directly")
        return _DirectTfBroadcaster(publisher, TFMessage)

    # -- callbacks -----------------------------------------------------------------------------

    def _on_camera_info(self, msg: CameraInfo) -> None:
        K = camera_info_to_K(msg)
        if K is None:
            self.get_logger().warning("camera_info has no valid K; ignored",
                                      throttle_duration_sec=WARN_PERIOD_S)
            return
        first = self._K is None
        self._K = K
        if first and self._waiting_image is not None:
            # drivers publish an image and its CameraInfo with one stamp, in either order
            self._on_image(self._waiting_image)
        self._waiting_image = None

    def _on_image(self, msg: Image) -> None:
        if self._K is None:
            self.get_logger().warning(f"waiting for {self.cfg.ros.camera_info_topic}: image held back",
                                      throttle_duration_sec=WARN_PERIOD_S)
            self._waiting_image = msg
            return
        try:
            gray = decode_image(msg)
        except ImageMessageError as exc:
            self.get_logger().warning(f"image skipped: {exc}", throttle_duration_sec=WARN_PERIOD_S)
            return
        frame = Frame(stamp_to_sec(msg.header.stamp), gray, self._K.copy())
        if not self._worker.put((frame, msg.header.stamp)):
            self.n_dropped += 1  # `latest`: the stale frame was dropped for this one

    def _on_speed(self, msg: Odometry) -> None:
        v = msg.twist.twist.linear
        speed = float(np.sqrt(v.x * v.x + v.y * v.y + v.z * v.z))
        if np.isfinite(speed):
            self.vo.scale.set_external_speed(speed)

    def _on_reset(self, request, response):
        with self._lock:
            self.vo.reset()
            self._path.poses.clear()
            self._last_stamp = None
        self._worker.clear()
        response.success = True
        response.message = "odometry reset: the next image starts a new trajectory at the origin"
        self.get_logger().info(response.message)
        return response

    # -- worker --------------------------------------------------------------------------------

    def _process(self, items) -> None:
        """On the worker thread: the odometry core, then publishing."""
        for frame, stamp_msg in items:
            try:
                with self._lock:
                    est = self.vo.process(frame)
                self._publish(est, stamp_msg)
                self.n_processed += 1
            except Exception as exc:  # noqa: BLE001 - the node must outlive any single frame
                self.get_logger().error(f"frame dropped: {type(exc).__name__}: {exc}",
                                        throttle_duration_sec=WARN_PERIOD_S)

    def _publish(self, est, stamp_msg) -> None:
        ros = self.cfg.ros
        if est.lost:
            self.get_logger().warning(f"tracking lost: {est.message}", throttle_duration_sec=WARN_PERIOD_S)
        T, cov, delta = camera_to_base(est.T_odom_cam, est.covariance, est.T_delta, self.T_base_cam)
        odom = Odometry()
        odom.header.stamp = stamp_msg
        odom.header.frame_id = ros.odom_frame
        odom.child_frame_id = ros.child_frame
        pose_to_msg(T, odom.pose.pose)
        odom.pose.covariance = [float(v) for v in cov.reshape(-1)]
        dt = est.stamp - self._last_stamp if self._last_stamp is not None else 0.0
        lin, ang = twist_from_delta(delta, dt)
        odom.twist.twist.linear.x, odom.twist.twist.linear.y, odom.twist.twist.linear.z = map(float, lin)
        odom.twist.twist.angular.x, odom.twist.twist.angular.y, odom.twist.twist.angular.z = map(float, ang)
        _, delta_cov, _ = camera_to_base(est.T_odom_cam, est.delta_covariance, est.T_delta, self.T_base_cam)
        twist_cov = delta_cov / dt ** 2 if dt > 0 else np.eye(6) * UNKNOWN_VARIANCE
        odom.twist.covariance = [float(v) for v in twist_cov.reshape(-1)]
        self._last_stamp = est.stamp
        self.odom_pub.publish(odom)

        pose = PoseStamped()
        pose.header = odom.header
        pose.pose = odom.pose.pose
        self._path.header.stamp = stamp_msg
        self._path.poses.append(pose)
        if len(self._path.poses) > ros.path_max_length:
            del self._path.poses[: len(self._path.poses) - ros.path_max_length]
        self.path_pub.publish(self._path)
        if self.tf_broadcaster is not None:
            self._publish_tf(odom)

    def _publish_tf(self, odom: Odometry) -> None:
        from geometry_msgs.msg import TransformStamped
        tf = TransformStamped()
        tf.header = odom.header
        tf.child_frame_id = odom.child_frame_id
        p, o = odom.pose.pose.position, odom.pose.pose.orientation
        tf.transform.translation.x, tf.transform.translation.y, tf.transform.translation.z = p.x, p.y, p.z
        tf.transform.rotation = o
        self.tf_broadcaster.sendTransform(tf)

    def shutdown(self) -> None:
        self._worker.close(timeout=5.0)
        if self.mapper is not None:
            self.mapper.close()


class _DirectTfBroadcaster:
    """The one method of tf2_ros.TransformBroadcaster the node uses, over a plain publisher."""

    def __init__(self, publisher, message_type):
        self._publisher, self._type = publisher, message_type

    def sendTransform(self, transform) -> None:  # noqa: N802 - tf2_ros's name
        self._publisher.publish(self._type(transforms=[transform]))


def _ros_default(value):
    """A ROS parameter default for a config leaf; an empty list is declared as a typed array."""
    if isinstance(value, list):
        if not value:
            return Parameter.Type.DOUBLE_ARRAY
        if all(isinstance(v, str) for v in value):
            return list(value)
        return [float(v) for v in value]
    return value


def main(args=None) -> None:
    rclpy.init(args=args)
    node = None
    try:
        node = VoNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except config_mod.ConfigError as exc:
        print(f"vo_node: error: {exc}")
        raise SystemExit(2)
    finally:
        if node is not None:
            node.shutdown()
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
