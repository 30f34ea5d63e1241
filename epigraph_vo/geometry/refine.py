"""Weighted, robust refinement of a relative pose on the essential manifold.

The eight-point solve minimizes an algebraic error, which is biased for the forward motion of a
car: with a short baseline it trades rotation against translation (the bas-relief ambiguity), and
on clean simulated KITTI pairs of 0.5 m it misses the direction of travel by 8-50 deg. This step
minimizes the weighted Sampson error instead, over the five degrees of freedom of ``E = [t]x R``
(``R`` on SO(3), ``t`` on the unit sphere): Levenberg-Marquardt with iteratively re-weighted least
squares under a Geman-McClure kernel, whose scale is annealed from ``8 s`` down to ``s``
(graduated non-convexity, Zhou et al. 2016; Yang et al. 2020), from one or more starting poses.
It is the "local optimization" that MAGSAC++ and LO-RANSAC run on their inliers, here driven by
per-match weights (the network's) instead of a consensus set.

Conventions (``CONVENTIONS.md``): ``X_2 = R X_1 + t``, ``x2^T E x1 = 0`` on normalized points.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from epigraph_vo.geometry.rotation import so3_exp
from epigraph_vo.geometry.se3 import skew

GNC_MIN_FACTOR = 8.0  # the annealing starts at >= 8 x the final kernel scale ...
GNC_MAX_STAGES = 8  # ... halving it at each stage, at most this many stages
MIN_MATCHES = 5  # the minimal problem: fewer weighted matches leave the pose as it is
STEP_TOLERANCE = 1e-4  # a stage ends at a step shorter than this (radians, and on the sphere)
_GENERATORS = np.stack([skew(e) for e in np.eye(3)])  # [3, 3, 3]: d/dw_k of exp([w]x) at 0


def sampson_residuals(E: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Signed Sampson errors ``[N]`` of ``E`` on ``N`` normalized homogeneous correspondences
    (``[N, 3]``, last coordinate 1; their squares are :func:`epigraph_vo.geometry.sampson_distance`)."""
    return _terms(E, _columns(x1), _columns(x2))[0]


def _columns(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(u, v)`` columns of ``[N, 3]`` points with last coordinate 1 (vector ops over ``N`` are
    several times faster than ``[N, 3] @ [3, 3]`` products in numpy)."""
    x = np.asarray(x, float)
    return np.ascontiguousarray(x[:, 0] / x[:, 2]), np.ascontiguousarray(x[:, 1] / x[:, 2])


def _apply(M, u, v):
    """``M [u, v, 1]^T`` as three ``[N]`` rows."""
    return [M[i, 0] * u + M[i, 1] * v + M[i, 2] for i in range(3)]


def _terms(E, p1, p2):
    """``(e, num, den, Ex1, Etx2)`` of the Sampson error (the last two as lists of rows)."""
    Ex1 = _apply(E, *p1)
    Etx2 = _apply(E.T, *p2)
    num = p2[0] * Ex1[0] + p2[1] * Ex1[1] + Ex1[2]
    den = np.maximum(Ex1[0] ** 2 + Ex1[1] ** 2 + Etx2[0] ** 2 + Etx2[1] ** 2, 1e-300)
    return num / np.sqrt(den), num, den, Ex1, Etx2


def _jacobian(E: np.ndarray, D: np.ndarray, p1, p2) -> np.ndarray:
    """``de/dp [N, P]`` of the Sampson errors, given ``D = dE/dp [9, P]`` (row-major ``E``)."""
    _, num, den, Ex1, Etx2 = _terms(E, p1, p2)
    root = np.sqrt(den)
    c = 0.5 * num / (den * root)
    cols = []
    for k in range(D.shape[1]):
        Dk = D[:, k].reshape(3, 3)
        Dx1 = _apply(Dk, *p1)
        Dtx2 = _apply(Dk.T, *p2)
        dnum = p2[0] * Dx1[0] + p2[1] * Dx1[1] + Dx1[2]
        dden = 2.0 * (Ex1[0] * Dx1[0] + Ex1[1] * Dx1[1] + Etx2[0] * Dtx2[0] + Etx2[1] * Dtx2[1])
        cols.append(dnum / root - c * dden)
    return np.stack(cols, axis=1)


def _tangent_basis(t: np.ndarray) -> np.ndarray:
    """Two unit vectors ``[2, 3]`` orthogonal to the unit ``t``."""
    a = np.eye(3)[int(np.argmin(np.abs(t)))]
    b1 = np.cross(t, a)
    b1 /= np.linalg.norm(b1)
    return np.stack([b1, np.cross(t, b1)])


def _dE_dparams(R: np.ndarray, t: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """``dE/d(w, b) [9, 5]`` of ``E = [t + b @ basis]x R exp([w]x)`` at ``w = b = 0``."""
    tx = skew(t)
    cols = [(tx @ R @ G).ravel() for G in _GENERATORS] + [(skew(v) @ R).ravel() for v in basis]
    return np.stack(cols, axis=1)


def _retract(R, t, basis, delta):
    t_new = t + delta[3:] @ basis
    return R @ so3_exp(delta[:3]), t_new / np.linalg.norm(t_new)


def _cost(e: np.ndarray, w: np.ndarray, s2: float) -> float:
    """Geman-McClure: ``sum w s^2 e^2 / (s^2 + e^2)``."""
    e2 = e * e
    return float(np.sum(w * s2 * e2 / (s2 + e2)))


def _weighted_median(values: np.ndarray, w: np.ndarray) -> float:
    order = np.argsort(values)
    cum = np.cumsum(w[order])
    return float(values[order][np.searchsorted(cum, 0.5 * cum[-1])])


def _levenberg_marquardt(R, t, x1, x2, w, s2: float, iterations: int):
    """``(R, t, cost)`` after at most ``iterations`` LM steps at a fixed kernel scale
    (``x1``, ``x2``: the ``(u, v)`` columns of :func:`_columns`)."""
    e = _terms(skew(t) @ R, x1, x2)[0]
    current, damping = _cost(e, w, s2), 1e-3
    for _ in range(iterations):
        basis = _tangent_basis(t)
        J = _jacobian(skew(t) @ R, _dE_dparams(R, t, basis), x1, x2)  # [N, 5]
        irls = w * (s2 / (s2 + e * e)) ** 2  # the Geman-McClure kernel's IRLS weight
        H = J.T @ (irls[:, None] * J)
        g = J.T @ (irls * e)
        improved = False
        for _ in range(6):  # raise the damping until a step lowers the cost
            try:
                delta = -np.linalg.solve(H + damping * np.diag(np.diag(H) + 1e-12), g)
            except np.linalg.LinAlgError:
                break
            R_new, t_new = _retract(R, t, basis, delta)
            e_new = _terms(skew(t_new) @ R_new, x1, x2)[0]
            new = _cost(e_new, w, s2)
            if new < current:
                converged = np.linalg.norm(delta) < STEP_TOLERANCE
                R, t, e, current = R_new, t_new, e_new, new
                damping, improved = max(damping / 10, 1e-9), True
                break
            damping *= 10
        if not improved or converged:
            break
    return R, t, current


def refine_relative_pose(starts: Sequence[tuple[np.ndarray, np.ndarray]], x1: np.ndarray,
                         x2: np.ndarray, weights: np.ndarray, scale: float,
                         iterations: int = 10, min_weight: float = 0.05):
    """Minimize ``sum_i w_i rho_s(e_i)`` over ``(R, t)``, ``e_i`` the Sampson error of match ``i``.

    starts: one or more ``(R [3, 3], t [3])`` starting poses (``X_2 = R X_1 + t``); each is
    refined at the first kernel scale and the one of lowest cost goes on through the schedule.
    The first scale is twice the weighted median residual of the best start, and at least
    ``8 scale``: a start that is degrees off leaves the inliers pixels away, and a kernel that
    narrow from the outset would treat them as outliers.
    x1, x2 ``[N, 3]``: normalized homogeneous points. weights ``[N]`` >= 0: matches below
    ``min_weight`` are left out. scale: the final kernel scale in normalized units (pixels over
    the focal length). iterations: LM steps per kernel scale.
    Returns ``(R, t)`` with ``|t| = 1``; the first start where fewer than five matches weigh.
    """
    w = np.asarray(weights, float)
    keep = w >= min_weight
    x1, x2, w = _columns(np.asarray(x1)[keep]), _columns(np.asarray(x2)[keep]), w[keep]
    starts = [(np.asarray(R, float), np.asarray(t, float) / np.linalg.norm(t)) for R, t in starts]
    if len(w) < MIN_MATCHES:
        return starts[0]
    residuals = [np.abs(_terms(skew(t) @ R, x1, x2)[0]) for R, t in starts]
    spread = min(_weighted_median(r, w) for r in residuals)
    stages = int(np.clip(np.ceil(np.log2(max(2.0 * spread / scale, GNC_MIN_FACTOR))), 0,
                         GNC_MAX_STAGES - 1))
    s2 = [(float(scale) * 2.0 ** k) ** 2 for k in range(stages, -1, -1)]
    runs = [_levenberg_marquardt(R, t, x1, x2, w, s2[0], iterations) for R, t in starts]
    R, t, _ = min(runs, key=lambda run: run[2])
    for s2_k in s2[1:]:
        R, t, _ = _levenberg_marquardt(R, t, x1, x2, w, s2_k, iterations)
    return R, t
