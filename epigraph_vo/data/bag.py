"""rosbag2 bags with ``rosbags`` (no ROS install needed): write camera bags, read frames back.

A camera bag holds, with the ROS 2 Jazzy message definitions (``Stores.ROS2_JAZZY``):

- ``camera/image_raw``: sensor_msgs/msg/Image, mono8 (or ``camera/image_raw/compressed``:
  sensor_msgs/msg/CompressedImage, png);
- ``camera/camera_info``: sensor_msgs/msg/CameraInfo, one per image;
- ``ground_truth``: nav_msgs/msg/Odometry, pose ``T_w_c`` in frame ``odom`` (the first camera),
  child frame ``camera_optical``, when the sequence has poses.

Stamps are the capture times of ``times.txt`` plus ``EPOCH_OFFSET_S``, because a zero stamp
means "latest" to tf2; stamps that are already Unix times (TUM's, from ``UNIX_STAMP_S`` on) are
kept as they are. The bag's receive time of each message equals its header stamp.
Bags are written under a temporary name and renamed when complete.
"""
from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from epigraph_vo.config import RosConfig
from epigraph_vo.data.frame import Frame
from epigraph_vo.data.image_msg import ImageMessageError, decode_compressed, decode_image
from epigraph_vo.data.undistortion import UndistortionError
from epigraph_vo.errors import EpigraphError
from epigraph_vo.files import atomic_path

log = logging.getLogger(__name__)

IMAGE_TOPIC = RosConfig().image_topic
COMPRESSED_SUFFIX = "/compressed"  # image_transport's name for the compressed twin of a topic
CAMERA_INFO_TOPIC = RosConfig().camera_info_topic
GROUND_TRUTH_TOPIC = "ground_truth"
ODOM_FRAME = RosConfig().odom_frame
CAMERA_FRAME = "camera_optical"
EPOCH_OFFSET_S = 1_600_000_000  # 2020-09-13T12:26:40Z: KITTI's t = 0 becomes this ROS time
UNIX_STAMP_S = 1_000_000_000  # 2001-09-09: a first stamp from here on is a Unix time, not t from 0
STORAGES = ("mcap", "sqlite3")
BAG_VERSION = 9  # the rosbag2 metadata version Jazzy writes

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
ODOMETRY = "nav_msgs/msg/Odometry"


class BagError(EpigraphError):
    """A bag that cannot be written or read, or that lacks the topics asked for."""


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _ns(stamp_s: float) -> int:
    return int(round(stamp_s * 1e9))


def stamp_offset(first_stamp_s: float) -> float:
    """Seconds added to a sequence's stamps in a bag: ``EPOCH_OFFSET_S`` for stamps counted from
    the start (KITTI's), 0 for stamps that are already Unix times (TUM's)."""
    return 0.0 if first_stamp_s >= UNIX_STAMP_S else float(EPOCH_OFFSET_S)


# -- messages ------------------------------------------------------------------------------------


class _Messages:
    """Builds Jazzy messages from arrays with one typestore."""

    def __init__(self, typestore):
        self.ts = typestore
        self.T = typestore.types

    def header(self, stamp_ns: int, frame_id: str):
        stamp = self.T["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
        return self.T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)

    def image(self, stamp_ns: int, image: np.ndarray):
        h, w = image.shape
        return self.T[IMAGE](header=self.header(stamp_ns, CAMERA_FRAME), height=h, width=w, encoding="mono8",
                             is_bigendian=0, step=w, data=np.ascontiguousarray(image, np.uint8).reshape(-1))

    def compressed(self, stamp_ns: int, image: np.ndarray):
        import cv2

        ok, png = cv2.imencode(".png", image)
        if not ok:
            raise BagError("cannot encode an image as png")
        return self.T[COMPRESSED_IMAGE](header=self.header(stamp_ns, CAMERA_FRAME), format="mono8; png compressed",
                                        data=png.reshape(-1))

    def camera_info(self, stamp_ns: int, K: np.ndarray, shape: tuple[int, int], d=()):
        """d: a plumb_bob lens distortion (k1 k2 p1 p2 k3) the images were recorded with (none: zeros)."""
        roi = self.T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
        P = np.hstack([np.asarray(K, float), np.zeros((3, 1))])
        return self.T[CAMERA_INFO](header=self.header(stamp_ns, CAMERA_FRAME), height=shape[0], width=shape[1],
                                   distortion_model="plumb_bob", d=np.asarray(d, float) if len(d) else np.zeros(5), k=np.asarray(K, float).reshape(-1),
                                   r=np.eye(3).reshape(-1), p=P.reshape(-1), binning_x=0, binning_y=0, roi=roi)

    def pose(self, fields):
        """geometry_msgs/Pose from :class:`~epigraph_vo.data.odometry_msg.PoseFields`."""
        g = "geometry_msgs/msg/"
        (px, py, pz), (qx, qy, qz, qw) = fields.position, fields.orientation
        return self.T[g + "Pose"](position=self.T[g + "Point"](x=px, y=py, z=pz),
                                  orientation=self.T[g + "Quaternion"](x=qx, y=qy, z=qz, w=qw))

    def odometry(self, fields, frame_id: str, child_frame_id: str):
        """nav_msgs/Odometry from :class:`~epigraph_vo.data.odometry_msg.OdometryFields`."""
        g = "geometry_msgs/msg/"
        vec = lambda v: self.T[g + "Vector3"](x=v[0], y=v[1], z=v[2])  # noqa: E731
        twist = self.T[g + "Twist"](linear=vec(fields.linear), angular=vec(fields.angular))
        return self.T[ODOMETRY](
            header=self.header(fields.stamp_ns, frame_id), child_frame_id=child_frame_id,
            pose=self.T[g + "PoseWithCovariance"](pose=self.pose(fields.pose),
                                                  covariance=np.array(fields.pose_covariance)),
            twist=self.T[g + "TwistWithCovariance"](twist=twist, covariance=np.array(fields.twist_covariance)))

    def ground_truth(self, stamp_ns: int, T: np.ndarray):
        """nav_msgs/Odometry of a ground-truth pose ``T_w_c [4, 4]``: no twist, zero covariances."""
        from epigraph_vo.data.odometry_msg import OdometryFields, pose_fields

        zeros = (0.0,) * 36
        fields = OdometryFields(stamp_ns, pose_fields(T), zeros, (0.0,) * 3, (0.0,) * 3, zeros)
        return self.odometry(fields, ODOM_FRAME, CAMERA_FRAME)


# -- writing -------------------------------------------------------------------------------------


def _writer(path: Path, storage: str):
    from rosbags.rosbag2 import StoragePlugin, Writer

    if storage not in STORAGES:
        raise BagError(f"storage must be one of {', '.join(STORAGES)}, got {storage!r}")
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    return Writer(path, version=BAG_VERSION, storage_plugin=plugin)


def write_camera_bag(out: str | os.PathLike, frames: Iterable[Frame], poses: np.ndarray | None = None,
                     storage: str = "mcap", compressed: bool = False, progress: bool = True,
                     overwrite: bool = False, distortion=()) -> Path:
    """Write ``frames`` (and ground-truth ``T_w_c [N, 4, 4]`` at the same images) as a bag at ``out``.

    Frame stamps get ``EPOCH_OFFSET_S`` added unless the first is a Unix time. ``out`` appears
    only when the bag is complete; an existing folder there is replaced (once the new bag is
    complete) only with ``overwrite``. Poses must be finite. ``distortion``: the plumb_bob ``d``
    of the lens the images were recorded with, for the CameraInfo (none: rectified). Returns ``out``.
    """
    from tqdm import tqdm

    ts = _typestore()
    make = _Messages(ts)
    image_topic = IMAGE_TOPIC + COMPRESSED_SUFFIX if compressed else IMAGE_TOPIC
    total = len(frames) if hasattr(frames, "__len__") else None
    if poses is not None and total is not None and len(poses) != total:
        raise BagError(f"{len(poses)} poses for {total} images")
    if poses is not None and not np.isfinite(poses).all():
        bad = int(np.flatnonzero(~np.isfinite(np.asarray(poses)).reshape(len(poses), -1).all(axis=1))[0])
        raise BagError(f"ground-truth pose {bad} is not finite")
    with atomic_path(out, overwrite=overwrite) as tmp, _writer(tmp, storage) as writer:
        image_conn = writer.add_connection(image_topic, COMPRESSED_IMAGE if compressed else IMAGE, typestore=ts)
        info_conn = writer.add_connection(CAMERA_INFO_TOPIC, CAMERA_INFO, typestore=ts)
        gt_conn = writer.add_connection(GROUND_TRUTH_TOPIC, ODOMETRY, typestore=ts) if poses is not None else None
        offset = None
        for i, frame in enumerate(tqdm(frames, total=total, desc="bag", unit="frame", disable=not progress)):
            offset = stamp_offset(frame.stamp) if offset is None else offset
            ns = _ns(frame.stamp + offset)
            msg = make.compressed(ns, frame.image) if compressed else make.image(ns, frame.image)
            writer.write(image_conn, ns, ts.serialize_cdr(msg, image_conn.msgtype))
            writer.write(info_conn, ns, ts.serialize_cdr(make.camera_info(ns, frame.K, frame.image.shape, distortion), CAMERA_INFO))
            if gt_conn is not None:
                gt = make.ground_truth(ns, poses[i])
                writer.write(gt_conn, ns, ts.serialize_cdr(gt, ODOMETRY))
    return Path(out)


def write_odometry_bag(out: str | os.PathLike, estimates, ros: RosConfig, storage: str = "mcap") -> Path:
    """Write odometry estimates as nav_msgs/Odometry on ``ros.odom_topic``, as the node publishes them.

    estimates: a sequence of :class:`~epigraph_vo.odometry.estimate.OdometryEstimate`. The pose,
    covariance and twist are those of ``ros.child_frame`` (``ros.base_to_camera`` applied) in
    ``ros.odom_frame``; stamps are the estimates' image stamps.
    """
    from epigraph_vo.data.odometry_msg import extrinsic_to_T, odometry_fields

    ts = _typestore()
    make = _Messages(ts)
    T_base_cam = extrinsic_to_T(ros.base_to_camera)
    with atomic_path(out) as tmp, _writer(tmp, storage) as writer:
        conn = writer.add_connection(ros.odom_topic, ODOMETRY, typestore=ts)
        previous = None
        for est in estimates:
            fields = odometry_fields(est, previous, T_base_cam)
            msg = make.odometry(fields, ros.odom_frame, ros.child_frame)
            writer.write(conn, fields.stamp_ns, ts.serialize_cdr(msg, ODOMETRY))
            previous = est.stamp
    return Path(out)


# -- reading -------------------------------------------------------------------------------------


def _open(path: Path):
    from rosbags.highlevel import AnyReader, AnyReaderError

    if not (path / "metadata.yaml").is_file():
        raise BagError(f"{path}: not a rosbag2 bag (no metadata.yaml)")
    reader = AnyReader([path], default_typestore=_typestore())
    try:
        reader.open()
    except (AnyReaderError, OSError, ValueError, KeyError) as exc:
        raise BagError(f"{path}: cannot read the bag ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") \
            from None
    return reader


def _topics_present(reader) -> str:
    return ", ".join(f"{c.topic} ({c.msgtype})" for c in reader.connections) or "none"


def check_bag(path: str | os.PathLike) -> None:
    """Raise :class:`BagError` (one line naming the bag) unless ``path`` is a readable rosbag2 bag."""
    _open(Path(path)).close()


def select_topics(path: str | os.PathLike, wanted: list[str]) -> list[str]:
    """The bag's own names of the ``wanted`` topics (a leading ``/`` optional); :class:`BagError`
    naming the topics present when one is absent."""
    reader = _open(Path(path))
    try:
        present = {c.topic.lstrip("/"): c.topic for c in reader.connections}
        missing = [t for t in wanted if t.lstrip("/") not in present]
        if missing:
            raise BagError(f"{path}: no topic {', '.join(repr(t) for t in missing)}; "
                           f"topics present: {_topics_present(reader)}")
    finally:
        reader.close()
    return [present[t.lstrip("/")] for t in wanted]


def _decode_image(msg, msgtype: str) -> np.ndarray:
    """sensor_msgs Image or CompressedImage (png, jpeg) -> ``uint8 [H, W]`` grey."""
    try:
        return decode_compressed(msg) if msgtype == COMPRESSED_IMAGE else decode_image(msg)
    except ImageMessageError as exc:
        raise BagError(str(exc)) from None


def _stamp(msg) -> float:
    return float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec)


class BagSequence:
    """The frames of a rosbag2 bag, in order: iterating yields :class:`Frame` (stamp, grey image, K).

    image_topic: a sensor_msgs/Image topic, or its ``/compressed`` CompressedImage twin (tried
    when the raw topic is absent). K comes from the first message on ``camera_info_topic`` unless
    given; where that CameraInfo has a lens distortion and ``undistort`` is set, the images are
    undistorted as vo_node undistorts them (``ros.undistort``) and K is its ``P``. ``len()`` is the
    number of image messages.
    """

    def __init__(self, path: str | os.PathLike, image_topic: str = IMAGE_TOPIC,
                 camera_info_topic: str = CAMERA_INFO_TOPIC, K: np.ndarray | None = None,
                 undistort: bool = True):
        self.path = Path(path)
        self.undistortion = None
        reader = _open(self.path)
        try:
            self.image_topic, self.image_type, self._count = self._find_images(reader, image_topic)
            if K is not None:
                self.K = np.asarray(K, float).reshape(3, 3)
            else:
                self.K, self.undistortion = self._read_camera(reader, camera_info_topic, undistort)
        finally:
            reader.close()

    def _find_images(self, reader, topic: str):
        wanted = [topic.lstrip("/"), topic.lstrip("/") + COMPRESSED_SUFFIX]
        for name in wanted:
            conns = [c for c in reader.connections if c.topic.lstrip("/") == name]
            if conns and conns[0].msgtype in (IMAGE, COMPRESSED_IMAGE):
                return conns[0].topic, conns[0].msgtype, sum(c.msgcount for c in conns)
        raise BagError(f"{self.path}: no image topic '{wanted[0]}' or '{wanted[1]}'; "
                       f"topics present: {_topics_present(reader)}")

    def _read_camera(self, reader, topic: str, undistort: bool):
        """K of the first usable CameraInfo, and the undistortion its distortion asks for (or None)."""
        from epigraph_vo.data.undistortion import camera_model, rectification

        conns = [c for c in reader.connections if c.topic.lstrip("/") == topic.lstrip("/")]
        # an empty connection list would mean "every topic" to rosbags
        for conn, _, raw in reader.messages(connections=conns) if conns else ():
            msg = reader.deserialize(raw, conn.msgtype)
            K = np.asarray(msg.k, float).reshape(3, 3)
            if not (K[0, 0] > 0 and K[1, 1] > 0):
                continue
            camera = camera_model(msg)
            try:
                K, undistortion = rectification(camera, K, undistort)
            except UndistortionError as exc:
                log.warning("%s: images used as they are, distorted: %s", self.path, exc)
                return K, None
            if undistortion is not None:
                log.info("%s: undistorting the images (%s); their intrinsics are camera_info's P", self.path,
                         camera.model)
            return K, undistortion
        raise BagError(f"{self.path}: no usable CameraInfo on '{topic}' (pass the intrinsics instead); "
                       f"topics present: {_topics_present(reader)}")

    def __len__(self) -> int:
        return self._count

    def __iter__(self) -> Iterator[Frame]:
        reader = _open(self.path)
        try:
            conns = [c for c in reader.connections if c.topic == self.image_topic]
            for conn, _, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                try:
                    image = _decode_image(msg, conn.msgtype)
                    if self.undistortion is not None:
                        image = self.undistortion(image)
                except (BagError, UndistortionError) as exc:
                    raise BagError(f"{self.path}: {self.image_topic} at t={_stamp(msg):.6f}: {exc}") from None
                yield Frame(stamp=_stamp(msg), image=image, K=self.K.copy())
        finally:
            reader.close()


def read_ground_truth(path: str | os.PathLike, topic: str = GROUND_TRUTH_TOPIC) -> tuple[np.ndarray, np.ndarray]:
    """Stamps ``[N]`` (s) and poses ``T_w_c [N, 4, 4]`` of the nav_msgs/Odometry messages on ``topic``."""
    from epigraph_vo.data.odometry_msg import pose_from_fields

    path = Path(path)
    reader = _open(path)
    try:
        conns = [c for c in reader.connections if c.topic.lstrip("/") == topic.lstrip("/")]
        if not conns:
            raise BagError(f"{path}: no ground-truth topic '{topic}'; topics present: {_topics_present(reader)}")
        stamps, poses = [], []
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            stamps.append(_stamp(msg))
            poses.append(pose_from_fields((p.x, p.y, p.z), (q.x, q.y, q.z, q.w)))
    finally:
        reader.close()
    return np.array(stamps), np.stack(poses) if poses else np.zeros((0, 4, 4))
