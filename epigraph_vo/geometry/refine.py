"""Weighted, robust refinement of a relative pose on the essential manifold.

The eight-point solve minimizes an algebraic error, which is biased for the forward motion of a
car: with a short baseline it trades rotation against translation (the bas-relief ambiguity), and
on clean simulated KITTI pairs of 0.5 m it misses the direction of travel by 8-50 deg. This step
minimizes the weighted Sampson error instead, over the five degrees of freedom of ``E = [t]x R``
(``R`` on SO(3), ``t`` on the unit sphere): Levenberg-Marquardt with iteratively re-weighted least
squares under a Geman-McClure kernel, whose scale is annealed by halving down to ``s`` from the
spread of the start's residuals, at least ``8 s`` (graduated non-convexity, Zhou et al. 2016;
Yang et al. 2020), from one or more starting poses. The Sampson terms are those of
:func:`epigraph_vo.geometry.epipolar.sampson_terms`.
It is the "local optimization" that MAGSAC++ and LO-RANSAC run on their inliers, here driven by
per-match weights (the network's) instead of a consensus set.

Conventions (``CONVENTIONS.md``): ``X_2 = R X_1 + t``, ``x2^T E x1 = 0`` on normalized points.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from epigraph_vo.geometry.epipolar import sampson_terms, uv_columns
from epigraph_vo.geometry.rotation import so3_exp
from epigraph_vo.geometry.se3 import skew

GNC_MIN_FACTOR = 8.0  # the annealing starts at >= 8 x the final kernel scale ...
GNC_MAX_STAGES = 8  # ... halving it at each stage, at most this many stages
MIN_MATCHES = 5  # the minimal problem: fewer weighted matches leave the pose as it is
FINAL_STAGE_FACTOR = 4  # the last stage, on every match, may take this many times the steps
COARSE_MATCHES = 512  # the annealing stages before the last use this many matches at most
STEP_TOLERANCE = 1e-4  # a stage ends at a step shorter than this (radians, and on the sphere)
_GENERATORS = np.stack([skew(e) for e in np.eye(3)])  # [3, 3, 3]: d/dw_k of exp([w]x) at 0


def _jacobian(E: np.ndarray, D: np.ndarray, p1, p2) -> np.ndarray:
    """``de/dp [N, P]`` of the Sampson errors, given ``D = dE/dp [9, P]`` (row-major ``E``).

    With ``e = num / sqrt(den)``: ``d num / dE_ij = x2_i x1_j`` and ``d den / dE_ij =
    2 [i < 2] (E x1)_i x1_j + 2 [j < 2] x2_i (E^T x2)_j``, so ``de/dE_ij = A_i x1_j - x2_i d_j``
    with ``A_i = x2_i / sqrt(den) - c (E x1)_i [i < 2]``, ``d_j = c (E^T x2)_j [j < 2]`` and
    ``c = num / den^1.5``; then one ``[N, 9] @ [9, P]`` product.
    """
    _, num, den, Ex1, Etx2 = sampson_terms(E, p1, p2)
    root = np.sqrt(den)
    c = num / (den * root)
    x1 = (p1[0], p1[1], 1.0)
    x2 = (p2[0], p2[1], 1.0)
    A = (x2[0] / root - c * Ex1[0], x2[1] / root - c * Ex1[1], 1.0 / root)
    d = (c * Etx2[0], c * Etx2[1])
    G = np.empty((len(num), 9))
    for i in range(3):
        for j in range(3):
            G[:, 3 * i + j] = A[i] * x1[j] - x2[i] * d[j] if j < 2 else A[i]
    return G @ D


def _tangent_basis(t: np.ndarray) -> np.ndarray:
    """Two unit vectors ``[2, 3]`` orthogonal to the unit ``t`` (the cross products written out:
    numpy's ``cross`` has a large fixed cost, and each LM step asks for two)."""
    a = np.eye(3)[int(np.argmin(np.abs(t)))]
    b1 = _cross(t, a)
    b1 /= np.linalg.norm(b1)
    return np.array([b1, _cross(t, b1)])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two 3-vectors, term for term as numpy computes it."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _dE_dparams(R: np.ndarray, t: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """``dE/d(w, b) [9, 5]`` of ``E = [t + b @ basis]x R exp([w]x)`` at ``w = b = 0``."""
    txR = skew(t) @ R
    D = np.empty((9, 5))
    for k, G in enumerate(_GENERATORS):
        D[:, k] = (txR @ G).ravel()
    for k, v in enumerate(basis):
        D[:, 3 + k] = (skew(v) @ R).ravel()
    return D


def _retract(R, t, basis, delta):
    t_new = t + delta[3:] @ basis
    return R @ so3_exp(delta[:3]), t_new / np.linalg.norm(t_new)


def geman_mcclure(e: np.ndarray, w: np.ndarray, s2: float) -> float:
    """The Geman-McClure cost ``sum w s^2 e^2 / (s^2 + e^2)`` of residuals ``e`` at kernel ``s``
    (``s2 = s^2``, in the residuals' units)."""
    e2 = e * e
    return float(np.sum(w * s2 * e2 / (s2 + e2)))


def _weighted_quantile(values: np.ndarray, w: np.ndarray, q: float) -> float:
    order = np.argsort(values)
    cum = np.cumsum(w[order])
    return float(values[order][min(np.searchsorted(cum, q * cum[-1]), len(values) - 1)])


def _levenberg_marquardt(R, t, x1, x2, w, s2: float, iterations: int):
    """``(R, t, cost)`` after at most ``iterations`` LM steps at a fixed kernel scale
    (``x1``, ``x2``: :func:`~epigraph_vo.geometry.epipolar.uv_columns`)."""
    e = sampson_terms(skew(t) @ R, x1, x2)[0]
    current, damping = geman_mcclure(e, w, s2), 1e-3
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
            e_new = sampson_terms(skew(t_new) @ R_new, x1, x2)[0]
            new = geman_mcclure(e_new, w, s2)
            if new < current:
                converged = np.linalg.norm(delta) < STEP_TOLERANCE
                R, t, e, current = R_new, t_new, e_new, new
                damping, improved = max(damping / 10, 1e-9), True
                break
            damping *= 10
        if not improved or converged:
            break
    return R, t, current


def robust_cost(R: np.ndarray, t: np.ndarray, x1: np.ndarray, x2: np.ndarray,
                weights: np.ndarray, scale: float) -> float:
    """``sum_i w_i rho_s(e_i)`` of one pose: the cost :func:`refine_relative_pose` minimizes at
    its final kernel scale (``scale`` in normalized units), over every match."""
    t = np.asarray(t, float) / np.linalg.norm(t)
    e = sampson_terms(skew(t) @ np.asarray(R, float), uv_columns(x1), uv_columns(x2))[0]
    return geman_mcclure(e, np.asarray(weights, float), float(scale) ** 2)


def refine_relative_pose(starts: Sequence[tuple[np.ndarray, np.ndarray]], x1: np.ndarray,
                         x2: np.ndarray, weights: np.ndarray, scale: float,
                         iterations: int = 5, min_weight: float = 0.05):
    """Minimize ``sum_i w_i rho_s(e_i)`` over ``(R, t)``, ``e_i`` the Sampson error of match ``i``.

    starts: one or more ``(R [3, 3], t [3])`` starting poses (``X_2 = R X_1 + t``); each is
    refined at the first kernel scale and the one of lowest cost goes on through the schedule.
    The first scale is twice the weighted median residual of the best start, and at least
    ``8 scale``: a start that is degrees off leaves the inliers pixels away, and a kernel that
    narrow from the outset would treat them as outliers. The stages before the last run on an
    evenly strided subset of at most ``COARSE_MATCHES`` matches: they only find the basin.
    x1, x2 ``[N, 3]``: normalized homogeneous points. weights ``[N]`` >= 0: matches below
    ``min_weight`` are left out. scale: the final kernel scale in normalized units (pixels over
    the focal length). iterations: LM steps per kernel scale (the last stage may take
    ``FINAL_STAGE_FACTOR`` times as many: it decides the accuracy).
    Returns ``(R, t)`` with ``|t| = 1``; the first start where fewer than five matches weigh.
    """
    w = np.asarray(weights, float)
    keep = w >= min_weight
    x1, x2, w = uv_columns(np.asarray(x1)[keep]), uv_columns(np.asarray(x2)[keep]), w[keep]
    starts = [(np.asarray(R, float), np.asarray(t, float) / np.linalg.norm(t)) for R, t in starts]
    if len(w) < MIN_MATCHES:
        return starts[0]
    sub = np.linspace(0, len(w) - 1, min(len(w), COARSE_MATCHES)).astype(int)
    c1, c2, cw = (x1[0][sub], x1[1][sub]), (x2[0][sub], x2[1][sub]), w[sub]
    residuals = [np.abs(sampson_terms(skew(t) @ R, c1, c2)[0]) for R, t in starts]
    spread = min(_weighted_quantile(r, cw, 0.5) for r in residuals)
    stages = int(np.clip(np.ceil(np.log2(max(2.0 * spread / scale, GNC_MIN_FACTOR))), 1,
                         GNC_MAX_STAGES - 1))
    s2 = [(float(scale) * 2.0 ** k) ** 2 for k in range(stages, -1, -1)]
    runs = [_levenberg_marquardt(R, t, c1, c2, cw, s2[0], iterations) for R, t in starts]
    R, t, _ = min(runs, key=lambda run: run[2])
    for s2_k in s2[1:-1]:
        R, t, _ = _levenberg_marquardt(R, t, c1, c2, cw, s2_k, iterations)
    R, t, _ = _levenberg_marquardt(R, t, x1, x2, w, s2[-1], FINAL_STAGE_FACTOR * iterations)
    return R, t
