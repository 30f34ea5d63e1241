"""A car's motion between two frames: the arc of its turn (Scaramuzza et al., ICCV 2009).

A car's wheels roll along circles about one centre, so between two frames its camera (looking
ahead, ``y`` down) turns by a yaw ``theta`` about its own ``y`` axis, and camera 2's centre, seen
from camera 1, lies ``theta / 2`` off the optical axis in the ground plane: one parameter besides
the step's length. A pose that moves the camera much farther off the axis than that is a motion no
car makes (:func:`on_arc`); the odometry refuses it (``odometry.max_arc_deviation_deg``), and the
network's consensus stage looks for a pose on the arc instead (:func:`arc_hypothesis`, a
one-parameter consensus over every match, as Scaramuzza's 1-point RANSAC).

Poses are ``X_2 = R X_1 + t`` (``CONVENTIONS.md``).
"""
from __future__ import annotations

import numpy as np

from epigraph_vo.geometry.rotation import rotation_angle_deg
from epigraph_vo.geometry.se3 import camera2_centre, skew

MIN_FLOW_PX = 5.0  # below this median flow t's direction is too noisy to hold to the arc
COARSE_STEP_DEG = 0.5  # the yaw grid of :func:`arc_hypothesis`, then refined around its peak
FINE_STEP_DEG = 0.05
COARSE_MATCHES = 500  # the coarse grid scores an evenly strided subset of at most this many matches


def off_axis_deg(R: np.ndarray, t: np.ndarray) -> float:
    """The angle between the line of camera 2's centre seen from camera 1 (``-R^T t``) and camera
    1's optical axis, deg: forward or reversing alike. On a car's arc it is half the turn."""
    c = camera2_centre(R, t)
    norm = float(np.linalg.norm(c))
    return float(np.degrees(np.arccos(min(abs(c[2]) / norm, 1.0)))) if norm > 0 else 0.0


def reverses(R: np.ndarray, t: np.ndarray) -> bool:
    """Camera 2's centre lies behind camera 1: the camera moved backwards."""
    return float(camera2_centre(R, t)[2]) < 0.0


def on_arc(R: np.ndarray, t: np.ndarray, max_deviation_deg: float) -> bool:
    """Whether camera 2 lies at most ``max_deviation_deg`` plus half the rotation off camera 1's
    optical axis (forward or reversing): a step along the arc of a turn, allowing for the
    camera's mounting and the road's pitch and roll."""
    return off_axis_deg(R, t) <= max_deviation_deg + float(rotation_angle_deg(R)) / 2


def arc_pose(yaw_deg) -> tuple[np.ndarray, np.ndarray]:
    """``(R [..., 3, 3], t [..., 3])``, ``|t| = 1``: camera 2 turned ``yaw_deg`` about camera 1's
    ``y`` axis (positive: towards ``+x``, to the right of a camera with ``y`` down), its centre
    ahead on the arc, half the turn off the axis."""
    a = np.radians(np.asarray(yaw_deg, dtype=float))
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    R_12 = np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)
    R = np.swapaxes(R_12, -1, -2)  # camera 2's orientation in camera 1 is R^T
    centre = np.stack([np.sin(a / 2), z, np.cos(a / 2)], -1)
    return R, -np.einsum("...ij,...j->...i", R, centre)


def arc_hypothesis(x1: np.ndarray, x2: np.ndarray, focal: float, threshold_px: float,
                   max_yaw_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pose on the arc of the best consensus: ``(R, t, inliers [N])``.

    x1, x2 ``[N, 3]``: normalized homogeneous points. Each yaw is scored by MSAC, the sum of
    the squared Sampson errors (pixels, over ``focal``) truncated at ``threshold_px``; a match
    is an inlier below it. The yaw is searched in ``[-max_yaw_deg, max_yaw_deg]`` on a
    :data:`COARSE_STEP_DEG` grid (on at most :data:`COARSE_MATCHES` of the matches) and then on
    a :data:`FINE_STEP_DEG` grid about the best (on all of them); a tie goes to the smaller turn.
    The arc is only a model of the motion: its inliers are where a full pose is refined from.
    """
    coarse = np.arange(-max_yaw_deg, max_yaw_deg + COARSE_STEP_DEG / 2, COARSE_STEP_DEG)
    sub = np.linspace(0, len(x1) - 1, min(len(x1), COARSE_MATCHES)).astype(int)
    best = coarse[_best_yaw(coarse, x1[sub], x2[sub], focal, threshold_px)]
    fine = best + np.arange(-COARSE_STEP_DEG, COARSE_STEP_DEG + FINE_STEP_DEG / 2, FINE_STEP_DEG)
    yaw = fine[_best_yaw(fine, x1, x2, focal, threshold_px)]
    R, t = arc_pose(yaw)
    return R, t, _sampson_px(R[None], t[None], x1, x2, focal)[0] < threshold_px


def _best_yaw(yaws: np.ndarray, x1, x2, focal: float, threshold_px: float) -> int:
    """Index of the yaw of the lowest MSAC score (ties: the smallest ``|yaw|``)."""
    R, t = arc_pose(yaws)
    scores = (np.minimum(_sampson_px(R, t, x1, x2, focal), threshold_px) ** 2).sum(axis=1)
    return int(np.lexsort((np.abs(yaws), scores))[0])


def _sampson_px(R: np.ndarray, t: np.ndarray, x1: np.ndarray, x2: np.ndarray, focal: float) -> np.ndarray:
    """``[G, N]`` absolute Sampson errors in pixels of ``G`` poses ``R [G, 3, 3], t [G, 3]``."""
    E = skew(t) @ R
    Ex1 = x1 @ np.swapaxes(E, 1, 2)  # [G, N, 3]: E x1 per match
    Etx2 = x2 @ E  # E^T x2
    num = (Ex1 * x2).sum(axis=2)
    den = Ex1[..., 0] ** 2 + Ex1[..., 1] ** 2 + Etx2[..., 0] ** 2 + Etx2[..., 1] ** 2
    return np.abs(num) / np.sqrt(np.maximum(den, 1e-300)) * focal
