"""The camera's odometry expressed for the robot's base frame (REP-105), shared by the node and
by offline replay so both publish the same numbers."""
from __future__ import annotations

import numpy as np

from epigraph_vo.geometry import invert, make_pose, quat_to_rot, so3_log


def extrinsic_to_T(values) -> np.ndarray:
    """``[x, y, z, qw, qx, qy, qz]`` (the ``ros.base_to_camera`` parameter) -> ``T_base_cam``."""
    v = np.asarray(values, dtype=float).reshape(-1)
    if v.size != 7 or not np.all(np.isfinite(v)) or np.linalg.norm(v[3:]) < 1e-9:
        raise ValueError(f"ros.base_to_camera must be 7 numbers x y z qw qx qy qz, got {list(v)}")
    return make_pose(quat_to_rot(v[3:]), v[:3])


def camera_to_base(T_odom_cam: np.ndarray, cov: np.ndarray, T_delta: np.ndarray, T_base_cam: np.ndarray):
    """``(T_odom_base, covariance, delta_base)`` from the camera's pose, covariance and motion.

    odom is the base frame at the first image, so ``T_odom_base = T_bc @ T_c0_c @ inv(T_bc)``; the
    covariance and the per-frame motion are rotated into the base axes (rotation-only adjoint,
    exact for the orientation block and for a camera at the base origin).
    """
    T_cb = invert(T_base_cam)
    R = T_base_cam[:3, :3]
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[3:, 3:] = R
    return T_base_cam @ T_odom_cam @ T_cb, A @ cov @ A.T, T_base_cam @ T_delta @ T_cb


def twist_from_delta(delta: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear (m/s) and angular (rad/s) velocity in the moving frame from one frame's motion."""
    if dt <= 0:
        return np.zeros(3), np.zeros(3)
    return delta[:3, 3] / dt, so3_log(delta[:3, :3]) / dt
