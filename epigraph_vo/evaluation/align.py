"""Aligning an estimated trajectory to the ground truth before it is scored.

Monocular odometry recovers the trajectory up to a similarity, so ``sim3`` (Umeyama with scale) is
the default; ``se3`` keeps the scale, ``scale`` fixes only the scale, ``none`` scores the raw
estimate (as the KITTI devkit does). The results equal evo's ``PosePath3D.align``.
"""
from __future__ import annotations

import numpy as np

from epigraph_vo.errors import EpigraphError

ALIGN_MODES = ("none", "se3", "sim3", "scale")
DEFAULT_ALIGN = "sim3"  # monocular estimates have an arbitrary scale


class AlignmentError(EpigraphError):
    """Positions that determine no unique alignment (too few, or all on one line)."""


def umeyama(src: np.ndarray, dst: np.ndarray,
            with_scale: bool) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares ``(s, R, t)`` with ``dst ~ s R src + t`` (Umeyama, IEEE PAMI 13(4), 1991).

    ``src``, ``dst``: ``[N, 3]`` corresponding points. Returns scale ``s`` (1 unless
    ``with_scale``), rotation ``R`` ``[3, 3]`` and translation ``t`` ``[3]``.
    """
    src, dst = np.asarray(src, dtype=float), np.asarray(dst, dtype=float)
    if src.shape != dst.shape or src.ndim != 2:
        raise ValueError(f"point sets must be the same [N, m] shape, got {src.shape}, {dst.shape}")
    m = src.shape[1]
    mu_src, mu_dst = src.mean(axis=0), dst.mean(axis=0)  # eq. 34, 35
    var_src = np.mean(np.sum((src - mu_src) ** 2, axis=1))  # eq. 36
    cov = (dst - mu_dst).T @ (src - mu_src) / len(src)  # eq. 38
    U, d, Vt = np.linalg.svd(cov)
    if np.count_nonzero(d > np.finfo(float).eps) < m - 1:
        raise AlignmentError("positions are degenerate (fewer than 3 poses, or all on one line)")
    S = np.eye(m)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:  # eq. 39/43: a reflection is not a rotation
        S[-1, -1] = -1.0
    R = U @ S @ Vt  # eq. 40
    s = float(np.trace(np.diag(d) @ S) / var_src) if with_scale else 1.0  # eq. 42
    t = mu_dst - s * R @ mu_src  # eq. 41
    return s, R, t


def apply_sim3(poses: np.ndarray, s: float, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``[N, 4, 4]`` ``T_w_c`` -> poses in the aligned world: ``p' = s R p + t``, ``R' = R R_c``."""
    poses = np.asarray(poses, dtype=float)
    out = poses.copy()
    out[:, :3, :3] = R @ poses[:, :3, :3]
    out[:, :3, 3] = s * poses[:, :3, 3] @ R.T + t
    return out


def alignment(est: np.ndarray, gt: np.ndarray, mode: str) -> tuple[float, np.ndarray, np.ndarray]:
    """``(s, R, t)`` that maps the estimate's positions onto the ground truth's for ``mode``.

    ``scale`` uses the Sim(3) scale alone, as evo's ``correct_only_scale`` does.
    """
    if mode not in ALIGN_MODES:
        raise ValueError(f"unknown alignment '{mode}' (known: {', '.join(ALIGN_MODES)})")
    if mode == "none":
        return 1.0, np.eye(3), np.zeros(3)
    s, R, t = umeyama(est[:, :3, 3], gt[:, :3, 3], with_scale=mode != "se3")
    if mode == "scale":
        return s, np.eye(3), np.zeros(3)
    return s, R, t


def align_trajectory(est: np.ndarray, gt: np.ndarray, mode: str) -> np.ndarray:
    """The estimate ``[N, 4, 4]`` aligned to ``gt`` ``[N, 4, 4]`` by ``mode`` (a new array)."""
    return apply_sim3(est, *alignment(est, gt, mode))
