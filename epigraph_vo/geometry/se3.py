"""SE(3) poses as 4x4 matrices, the skew matrix, and the essential matrix of a relative pose."""
from __future__ import annotations

import numpy as np


def make_pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``[3, 3]`` rotation and ``[3]`` translation -> ``[4, 4]`` homogeneous transform."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(t, dtype=float).reshape(3)
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of ``[..., 4, 4]`` rigid transforms, using ``R^T`` (no general matrix inverse)."""
    T = np.asarray(T, dtype=float)
    R = T[..., :3, :3]
    t = T[..., :3, 3:]
    out = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3:] = -Rt @ t
    out[..., 3, 3] = 1.0
    return out


def compose(*Ts: np.ndarray) -> np.ndarray:
    """``T_1 @ T_2 @ ...`` for 4x4 transforms."""
    out = np.eye(4)
    for T in Ts:
        out = out @ T
    return out


def relative_pose(T_w_1: np.ndarray, T_w_2: np.ndarray) -> np.ndarray:
    """``T_rel = inv(T_w_1) @ T_w_2``: the pose of camera 2 in camera 1."""
    return invert(T_w_1) @ np.asarray(T_w_2, dtype=float)


def camera2_centre(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Camera 2's centre in camera 1 for the point map ``X_2 = R X_1 + t``: ``-R^T t``."""
    return -np.asarray(R, dtype=float).T @ np.asarray(t, dtype=float)


def skew(v: np.ndarray) -> np.ndarray:
    """``[..., 3]`` -> ``[..., 3, 3]`` with ``skew(a) @ b == cross(a, b)``."""
    v = np.asarray(v, dtype=float)
    if v.shape == (3,):  # one vector, as the refinement's every step asks: no stacking
        x, y, w = float(v[0]), float(v[1]), float(v[2])
        return np.array([[0.0, -w, y], [w, 0.0, -x], [-y, x, 0.0]])
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([z, -w, y, w, z, -x, -y, x, z], axis=-1).reshape(v.shape[:-1] + (3, 3))


def essential_from_Rt(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``E = [t]x R`` for the point map ``X_2 = R X_1 + t``."""
    return skew(np.asarray(t, dtype=float)) @ np.asarray(R, dtype=float)


def essential_from_relative_pose(T_rel: np.ndarray, unit: bool = True) -> np.ndarray:
    """``E`` of ``T_rel`` (pose of camera 2 in camera 1): ``(R, t) = inv(T_rel)``, ``E = [t]x R``.

    With ``unit=True`` the translation is scaled to unit norm first (E is defined up to scale).
    """
    T = invert(T_rel)
    t = T[:3, 3]
    n = np.linalg.norm(t)
    if unit and n > 0:
        t = t / n
    return essential_from_Rt(T[:3, :3], t)
