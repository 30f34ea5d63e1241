"""The window's factor graph in gtsam: Huber projection factors, relative-pose factors, anchors.

Keys: landmark ``j`` is the plain key ``j`` and window view ``v`` is ``POSE_KEY + v``. Plain
integers (not gtsam symbols) because gtsam's batch ``insertProjectionFactors`` takes its keys as
float64, exact only below 2**53. ``gtsam.Pose3`` is ``T_w_c`` with camera z forward, as in
``CONVENTIONS.md``; its tangent vector is ``(rotation, translation)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epigraph_vo.ba.tracks import Tracks

POSE_KEY = 1 << 40


@dataclass(frozen=True)
class RelativePoseFactor:
    """A measured ``T_rel = inv(T_w_i) @ T_w_j`` between window views, with its covariance.

    cov: ``[6, 6]`` in the order ``(tx, ty, tz, rx, ry, rz)`` (m^2, rad^2) in camera i's frame,
    like the odometry's covariances.
    """

    view_i: int
    view_j: int
    T_rel: np.ndarray
    cov: np.ndarray


def pose_key(view: int) -> int:
    return POSE_KEY + int(view)


def build_graph(tracks: Tracks, points: np.ndarray, T_w_c: np.ndarray, K: np.ndarray,
                relative: list[RelativePoseFactor], fixed_views: list[int], pixel_sigma: float,
                huber_k: float, anchor_sigma: float):
    """The window's ``(NonlinearFactorGraph, Values)``.

    tracks/points: observations and ``[n_tracks, 3]`` initial world points; T_w_c ``[V, 4, 4]``
    and K ``[V, 3, 3]`` per view; fixed_views get a prior of ``anchor_sigma`` (m, rad) at their
    current pose (the anchored oldest keyframes, and views nothing else constrains).
    """
    import gtsam

    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    for v in range(len(T_w_c)):
        values.insert(pose_key(v), gtsam.Pose3(T_w_c[v]))
    for j, X in enumerate(points):
        values.insert(j, np.asarray(X, dtype=float))
    _add_projections(graph, tracks, K, pixel_sigma, huber_k)
    for rel in relative:
        graph.add(gtsam.BetweenFactorPose3(pose_key(rel.view_i), pose_key(rel.view_j),
                                           gtsam.Pose3(rel.T_rel), _between_noise(rel)))
    anchor = gtsam.noiseModel.Isotropic.Sigma(6, anchor_sigma)
    for v in fixed_views:
        graph.add(gtsam.PriorFactorPose3(pose_key(v), gtsam.Pose3(T_w_c[v]), anchor))
    return graph, values


def solve(graph, values, max_iterations: int, relative_error_tol: float):
    """Levenberg-Marquardt with landmarks eliminated first (the Schur order of BA).

    Returns ``(values, iterations)``; gtsam's exceptions (an indeterminant system) propagate.
    """
    import gtsam

    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(int(max_iterations))
    params.setRelativeErrorTol(float(relative_error_tol))
    params.setLinearSolverType("SEQUENTIAL_CHOLESKY")
    params.setOrdering(_schur_ordering(values))
    optimizer = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
    result = optimizer.optimize()
    return result, int(optimizer.iterations())


def extract(values) -> tuple[np.ndarray, np.ndarray]:
    """``([V, 4, 4] T_w_c, [n, 3] world points)`` from solved values.

    gtsam's batch extractors return rows in key order: landmarks ``0..n-1``, then the views.
    """
    import gtsam

    rows = gtsam.utilities.extractPose3(values).reshape(-1, 4, 3)
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :3] = rows[:, :3, :]
    poses[:, :3, 3] = rows[:, 3, :]
    points = gtsam.utilities.extractPoint3(values).reshape(-1, 3)
    return poses, points


def _add_projections(graph, tracks: Tracks, K: np.ndarray, pixel_sigma: float,
                     huber_k: float) -> None:
    """One Huber ``GenericProjectionFactorCal3_S2`` per observation, inserted per view in C++."""
    import gtsam

    # the Huber threshold acts on the whitened residual, so it is given in sigmas
    model = gtsam.noiseModel.Robust.Create(
        gtsam.noiseModel.mEstimator.Huber.Create(huber_k / pixel_sigma),
        gtsam.noiseModel.Isotropic.Sigma(2, pixel_sigma))
    for v in np.unique(tracks.view):
        rows = np.nonzero(tracks.view == v)[0]
        cal = gtsam.Cal3_S2(K[v, 0, 0], K[v, 1, 1], K[v, 0, 1], K[v, 0, 2], K[v, 1, 2])
        landmarks = tracks.track[rows].astype(float).reshape(-1, 1)
        gtsam.utilities.insertProjectionFactors(graph, pose_key(v), landmarks,
                                                np.ascontiguousarray(tracks.pixels[rows].T),
                                                model, cal)


def _between_noise(rel: RelativePoseFactor):
    """The covariance moved to gtsam's between error: tangent at camera j, rotation first."""
    import gtsam

    R_ji = np.asarray(rel.T_rel, dtype=float)[:3, :3].T
    rotate = np.kron(np.eye(2), R_ji)
    cov_j = rotate @ np.asarray(rel.cov, dtype=float) @ rotate.T
    order = [3, 4, 5, 0, 1, 2]
    cov_j = cov_j[np.ix_(order, order)]
    return gtsam.noiseModel.Gaussian.Covariance(0.5 * (cov_j + cov_j.T))


def _schur_ordering(values):
    """Landmarks (small keys) before poses, so each point is eliminated into its cameras."""
    import gtsam

    ordering = gtsam.Ordering()
    for key in sorted(values.keys()):
        ordering.push_back(key)
    return ordering
