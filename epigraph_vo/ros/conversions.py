"""Between ROS 2 messages and the core's arrays. Quaternion order changes only here:
the core uses ``(w, x, y, z)``; ROS messages use ``(x, y, z, w)``."""
from __future__ import annotations

import numpy as np

from epigraph_vo.geometry import make_pose, quat_to_rot, rot_to_quat

ENCODINGS = {"mono8": 1, "bgr8": 3, "rgb8": 3}


class UnsupportedImage(ValueError):
    """An image message the node cannot use (encoding or layout); the node warns and skips it."""


def image_to_gray(msg) -> np.ndarray:
    """sensor_msgs/Image (mono8, bgr8, rgb8) -> ``[H, W]`` uint8, honouring the row ``step``."""
    channels = ENCODINGS.get(msg.encoding)
    if channels is None:
        raise UnsupportedImage(f"encoding '{msg.encoding}' (supported: {', '.join(ENCODINGS)})")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8) if not isinstance(msg.data, np.ndarray) else msg.data
    if h == 0 or w == 0 or step < w * channels or data.size < h * step:
        raise UnsupportedImage(f"{w}x{h} image with step {step} and {data.size} bytes is inconsistent")
    img = data[: h * step].reshape(h, step)[:, : w * channels].reshape(h, w, channels)
    if channels == 1:
        return img[:, :, 0].copy()
    r, g, b = (img[..., 2], img[..., 1], img[..., 0]) if msg.encoding == "bgr8" else (img[..., 0], img[..., 1], img[..., 2])
    return np.clip(0.299 * r + 0.587 * g + 0.114 * b + 0.5, 0, 255).astype(np.uint8)


def camera_info_to_K(msg) -> np.ndarray | None:
    """sensor_msgs/CameraInfo -> ``[3, 3]`` K, or None when it is unset (all zeros) or invalid."""
    K = np.asarray(msg.k, dtype=float).reshape(3, 3)
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        return None
    return K


def stamp_to_sec(stamp) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def pose_to_msg(T: np.ndarray, pose_msg) -> None:
    """Fill a geometry_msgs/Pose from ``[4, 4]``."""
    q = rot_to_quat(T[:3, :3])
    pose_msg.position.x, pose_msg.position.y, pose_msg.position.z = (float(v) for v in T[:3, 3])
    pose_msg.orientation.w = float(q[0])
    pose_msg.orientation.x, pose_msg.orientation.y, pose_msg.orientation.z = (float(v) for v in q[1:])


def pose_from_msg(pose_msg) -> np.ndarray:
    o, p = pose_msg.orientation, pose_msg.position
    return make_pose(quat_to_rot(np.array([o.w, o.x, o.y, o.z])), [p.x, p.y, p.z])
