"""Rotations: quaternions ``(w, x, y, z)`` with ``w >= 0``, rotation matrices, and so(3)."""
from __future__ import annotations

import numpy as np


def canonical_quat(q: np.ndarray) -> np.ndarray:
    """Unit-normalize ``[..., 4]`` quaternions and flip their sign so that ``w >= 0``.

    For ``w == 0`` the first non-zero of ``(x, y, z)`` is made positive, so the sign is unique.
    """
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    sign = np.sign(q[..., 0])
    for i in (1, 2, 3):
        sign = np.where(sign == 0, np.sign(q[..., i]), sign)
    return q * np.where(sign == 0, 1.0, sign)[..., None]


def quat_to_rot(q: np.ndarray) -> np.ndarray:
    """``[..., 4]`` quaternions ``(w, x, y, z)`` (normalized here) -> ``[..., 3, 3]`` rotations."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    R = np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], axis=-1)
    return R.reshape(q.shape[:-1] + (3, 3))


def rot_to_quat(R: np.ndarray) -> np.ndarray:
    """``[..., 3, 3]`` rotations -> canonical quaternions ``[..., 4]`` (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    flat = R.reshape(-1, 3, 3)
    out = np.empty((len(flat), 4))
    for n, M in enumerate(flat):
        tr = np.trace(M)
        candidates = np.array([tr, M[0, 0], M[1, 1], M[2, 2]])
        i = int(np.argmax(candidates))
        if i == 0:
            s = 2.0 * np.sqrt(max(1.0 + tr, 1e-300))
            q = [0.25 * s, (M[2, 1] - M[1, 2]) / s, (M[0, 2] - M[2, 0]) / s, (M[1, 0] - M[0, 1]) / s]
        elif i == 1:
            s = 2.0 * np.sqrt(max(1.0 + M[0, 0] - M[1, 1] - M[2, 2], 1e-300))
            q = [(M[2, 1] - M[1, 2]) / s, 0.25 * s, (M[0, 1] + M[1, 0]) / s, (M[0, 2] + M[2, 0]) / s]
        elif i == 2:
            s = 2.0 * np.sqrt(max(1.0 + M[1, 1] - M[0, 0] - M[2, 2], 1e-300))
            q = [(M[0, 2] - M[2, 0]) / s, (M[0, 1] + M[1, 0]) / s, 0.25 * s, (M[1, 2] + M[2, 1]) / s]
        else:
            s = 2.0 * np.sqrt(max(1.0 + M[2, 2] - M[0, 0] - M[1, 1], 1e-300))
            q = [(M[1, 0] - M[0, 1]) / s, (M[0, 2] + M[2, 0]) / s, (M[1, 2] + M[2, 1]) / s, 0.25 * s]
        out[n] = q
    return canonical_quat(out).reshape(R.shape[:-2] + (4,))


def so3_exp(rotvec: np.ndarray) -> np.ndarray:
    """Axis-angle ``[3]`` (radians) -> rotation ``[3, 3]`` (Rodrigues)."""
    w = np.asarray(rotvec, dtype=float).reshape(3)
    theta = np.linalg.norm(w)
    W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if theta < 1e-8:
        return np.eye(3) + W + 0.5 * W @ W
    return np.eye(3) + np.sin(theta) / theta * W + (1 - np.cos(theta)) / theta**2 * W @ W


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation ``[3, 3]`` -> axis-angle ``[3]`` in radians (via the quaternion, stable near pi)."""
    q = rot_to_quat(R)
    v = q[1:]
    s = np.linalg.norm(v)
    if s < 1e-12:
        return 2.0 * v
    return 2.0 * np.arctan2(s, q[0]) * v / s


def rotation_angle_deg(R: np.ndarray) -> np.ndarray:
    """Angle of rotation(s) ``[..., 3, 3]`` in degrees, ``acos((trace - 1) / 2)`` clipped to [-1, 1]."""
    R = np.asarray(R, dtype=float)
    c = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))
