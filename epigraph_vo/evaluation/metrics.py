"""Trajectory and two-view pose errors as plain functions over ``[N, 4, 4]`` ``T_w_c`` arrays.

- APE (per frame) and ATE RMSE, RPE (per-frame deltas): as evo computes them.
- DRE / DTE (degrees, ``CONVENTIONS.md``) per image pair, and the SuperGlue-style pose AUC.
- The KITTI odometry metric, as the official devkit (``evaluate_odometry.cpp``) computes it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epigraph_vo.geometry import invert, rot_to_quat, rotation_angle_deg

KITTI_LENGTHS_M = (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)  # devkit segments
KITTI_STEP_FRAMES = 10  # devkit: a segment starts every 10 frames (every second at 10 Hz)


# ---------------------------------------------------------------------------------------------
# Two-view errors


def dre_deg(R_gt: np.ndarray, R_est: np.ndarray) -> np.ndarray:
    """Rotation error ``acos((trace(R_gt^T R_est) - 1) / 2)`` in degrees, over ``[..., 3, 3]``."""
    return rotation_angle_deg(np.swapaxes(R_gt, -1, -2) @ np.asarray(R_est, dtype=float))


def dte_deg(t_gt: np.ndarray, t_est: np.ndarray) -> np.ndarray:
    """Angle between translation directions ``[..., 3]`` in degrees (NaN where one is zero)."""
    t_gt, t_est = np.asarray(t_gt, dtype=float), np.asarray(t_est, dtype=float)
    norms = np.linalg.norm(t_gt, axis=-1) * np.linalg.norm(t_est, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.sum(t_gt * t_est, axis=-1) / norms
    return np.where(norms > 0, np.degrees(np.arccos(np.clip(c, -1.0, 1.0))), np.nan)


def pose_auc(errors_deg: np.ndarray, thresholds=(5, 10, 20)) -> list[float]:
    """Area under the recall curve of pose errors up to each threshold, normalized to [0, 1].

    ``errors_deg`` ``[M]`` are typically ``max(DRE, DTE)``; NaN (a failed pair) counts as a miss.
    As in SuperGlue's ``pose_auc``: recall steps up at each sorted error.
    """
    errors = np.asarray(errors_deg, dtype=float).reshape(-1)
    errors = np.sort(np.where(np.isnan(errors), np.inf, errors))
    recall = np.arange(1, len(errors) + 1) / max(len(errors), 1)
    errors, recall = np.r_[0.0, errors], np.r_[0.0, recall]
    aucs = []
    for t in thresholds:
        last = np.searchsorted(errors, t)
        r = np.r_[recall[:last], recall[last - 1]]
        e = np.r_[errors[:last], t]
        aucs.append(float(np.trapezoid(r, x=e) / t))
    return aucs


def relative_poses(poses: np.ndarray, delta: int = 1) -> np.ndarray:
    """``T_rel = inv(T_i) @ T_{i+delta}`` for each i: ``[N - delta, 4, 4]``."""
    poses = np.asarray(poses, dtype=float)
    return invert(poses[:-delta]) @ poses[delta:]


def pair_errors(gt: np.ndarray, est: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """DRE and DTE (degrees, ``[N - 1]`` each) of consecutive relative poses, est against gt."""
    rel_gt, rel_est = relative_poses(gt), relative_poses(est)
    return (dre_deg(rel_gt[:, :3, :3], rel_est[:, :3, :3]),
            dte_deg(rel_gt[:, :3, 3], rel_est[:, :3, 3]))


# ---------------------------------------------------------------------------------------------
# Trajectory errors


def angle_deg(R: np.ndarray) -> np.ndarray:
    """Rotation angle ``[...]`` in degrees of ``[..., 3, 3]``, stable near 0 (via quaternions)."""
    q = rot_to_quat(R)
    return np.degrees(2.0 * np.arctan2(np.linalg.norm(q[..., 1:], axis=-1), q[..., 0]))


def ape(gt: np.ndarray, est: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Absolute pose error per frame: translation ``[N]`` m and rotation angle ``[N]`` degrees."""
    gt, est = np.asarray(gt, dtype=float), np.asarray(est, dtype=float)
    t_err = np.linalg.norm(est[:, :3, 3] - gt[:, :3, 3], axis=1)
    r_err = angle_deg(np.swapaxes(est[:, :3, :3], 1, 2) @ gt[:, :3, :3])
    return t_err, r_err


def ate_rmse(gt: np.ndarray, est: np.ndarray) -> float:
    """Absolute trajectory error: RMSE of the per-frame position errors, metres."""
    return rms(ape(gt, est)[0])


def rpe(gt: np.ndarray, est: np.ndarray, delta: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Relative pose error over ``delta`` frames: translation ``[N - delta]`` m, rotation degrees.

    ``E_i = inv(inv(Q_i) Q_{i+d}) inv(P_i) P_{i+d}`` (Sturm et al. 2012); Q gt, P estimate.
    """
    E = invert(relative_poses(gt, delta)) @ relative_poses(est, delta)
    return np.linalg.norm(E[:, :3, 3], axis=1), angle_deg(E[:, :3, :3])


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def distances(poses: np.ndarray) -> np.ndarray:
    """Distance travelled up to each frame ``[N]`` (metres), starting at 0."""
    steps = np.linalg.norm(np.diff(np.asarray(poses)[:, :3, 3], axis=0), axis=1)
    return np.r_[0.0, np.cumsum(steps)]


# ---------------------------------------------------------------------------------------------
# KITTI odometry metric


@dataclass(frozen=True)
class KittiError:
    """Devkit averages over all segments: ``t_rel`` in %, ``r_rel`` in deg/100 m (NaN if none)."""

    t_rel: float
    r_rel: float
    n_segments: int


def _segment_ends(dist: np.ndarray, first: int, length: float) -> int:
    """First frame whose distance exceeds ``dist[first] + length`` (devkit: strictly), or -1."""
    beyond = np.flatnonzero(dist[first:] > dist[first] + length)
    return first + int(beyond[0]) if len(beyond) else -1


def kitti_odometry_error(gt: np.ndarray, est: np.ndarray, lengths=KITTI_LENGTHS_M,
                         step: int = KITTI_STEP_FRAMES) -> KittiError:
    """The KITTI odometry metric over segments of ``lengths`` metres starting every ``step`` frames.

    Per segment, ``E = inv(inv(P_a) P_b) inv(Q_a) Q_b``; translation error ``|t_E| / len`` and
    rotation error ``angle(E) / len`` (rad/m) are averaged over all segments, as the devkit does.
    """
    gt, est = np.asarray(gt, dtype=float), np.asarray(est, dtype=float)
    dist = distances(gt)
    t_errs, r_errs = [], []
    for first in range(0, len(gt), step):
        for length in lengths:
            last = _segment_ends(dist, first, length)
            if last < 0:
                continue
            E = invert(invert(est[first]) @ est[last]) @ invert(gt[first]) @ gt[last]
            t_errs.append(np.linalg.norm(E[:3, 3]) / length)
            r_errs.append(np.radians(rotation_angle_deg(E[:3, :3])) / length)
    if not t_errs:
        return KittiError(float("nan"), float("nan"), 0)
    return KittiError(100.0 * float(np.mean(t_errs)),
                      float(np.degrees(np.mean(r_errs))) * 100.0, len(t_errs))
