"""Between ROS 2 messages and the core's arrays. Quaternion order changes only here:
the core uses ``(w, x, y, z)``; ROS messages use ``(x, y, z, w)``."""
from __future__ import annotations

import numpy as np

from epigraph_vo.geometry import make_pose, quat_to_rot, rot_to_quat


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
