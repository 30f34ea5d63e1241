"""The pose of a pair measured from the motion constant velocity predicts, not searched for.

ORB-SLAM's tracking with its motion model (Mur-Artal et al., T-RO 2015) projects the map with the
predicted pose, searches for matches in a window around each projection and optimizes the pose
from the prediction. The two-view form: the guided retry finds the matches near the predicted
motion's epipolar lines (``odometry.guided_retry``), and :func:`pose_from_prediction` refines the
predicted pose on them, a local minimum of a robust Sampson cost next to the prediction.

A free five-point search on those matches may end elsewhere. At highway speed a second apart, a
pair keeps 40-60 matches, 15-20 of them true, all near the epipole: a 28 deg turn or a reversed
translation explains about as many as the true motion, and the car gates refuse it, so the
frame was lost. Started from the prediction, the refinement keeps the translation's sign and
stays in the basin of a motion a car can make; the pose still has to pass every gate.
"""
from __future__ import annotations

import numpy as np

from epigraph_vo.geometry import invert, mean_focal, normalize_points
from epigraph_vo.geometry.epipolar import sampson_residuals
from epigraph_vo.geometry.refine import refine_relative_pose
from epigraph_vo.geometry.se3 import essential_from_Rt
from epigraph_vo.solvers.base import PoseEstimate


def point_map(T_rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(R, t)`` of ``X_2 = R X_1 + t`` with ``|t| = 1`` from ``T_rel``, the pose of camera 2 in
    camera 1 (``PoseEstimate.T_rel``'s inverse)."""
    T = invert(T_rel)
    return T[:3, :3], T[:3, 3] / np.linalg.norm(T[:3, 3])


def pose_from_prediction(matches, K0: np.ndarray, K1: np.ndarray, T_rel: np.ndarray,
                         threshold_px: float) -> PoseEstimate:
    """The predicted pose ``T_rel`` (camera 2 in camera 1, a translation that is not zero)
    refined on ``matches`` (``kpts0``, ``kpts1`` in pixels), under a Geman-McClure kernel of
    ``threshold_px``; its inliers are the matches within ``threshold_px`` (Sampson) of it."""
    x1, x2 = normalize_points(matches.kpts0, K0), normalize_points(matches.kpts1, K1)
    focal = mean_focal(K0, K1)
    R, t = refine_relative_pose([point_map(T_rel)], x1, x2, np.ones(len(x1)), threshold_px / focal)
    residual_px = np.abs(sampson_residuals(essential_from_Rt(R, t), x1, x2)) * focal
    return PoseEstimate(R=R, t=t, inliers=residual_px < threshold_px,
                        message="refined from the constant-velocity prediction")
