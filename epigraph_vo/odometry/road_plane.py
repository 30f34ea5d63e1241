"""The road plane below a car's camera, from one pair's inliers: the metric scale of its translation.

``ground_height_unit`` gives the road's distance below camera 1 in units of the pair's baseline,
with a 1-sigma; the camera's known height over it is the pair's length in metres.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

GROUND_MAX_TILT_DEG = 15.0  # the road normal may differ this much from the camera's down axis
GROUND_INLIER_REL = 0.05  # triangulated plane inliers: within this share of the camera height
GROUND_RANSAC_ITERS = 64
GROUND_INLIER_PX = 0.5  # inverse_depth plane inliers: within this many pixels of image 2
# A road fit's length error over its least-squares 1-sigma: the pair's pose error is common to
# all its points, so a fit is surer than it should be. Measured on the tuning drive (seed 55) over
# every quartile of the fit's sigma (docs/BENCHMARKS.md): about 7x for the inverse-depth fit and
# 3x that for the triangulated one, whose equal weights let its far points count as sure ones.
GROUND_SIGMA_GAIN = {"inverse_depth": 7.0, "triangulated": 21.0}


class GroundHeight(NamedTuple):
    """The road's distance below camera 1 in units of the pair's baseline, its relative 1-sigma
    (the fit's least-squares sigma times its method's ``GROUND_SIGMA_GAIN``; the aligned fit's
    from its ``correlation``), the method, and the share of such fits that are gross errors
    (the aligned fit's from its correlation; the speed filter weighs a fit far off against it)."""

    height: float
    rel_sigma: float
    method: str = "inverse_depth"
    correlation: float = float("nan")  # the aligned fit's best NCC (road_alignment); NaN: matched
    gross: float = 0.0  # the chance that a fit like this one is a gross error, in [0, 1)


def ground_height_unit(x1: np.ndarray, x2: np.ndarray, R: np.ndarray, t: np.ndarray, *,
                       min_y: float, rng: np.random.Generator | None = None, min_points: int = 20,
                       method: str = "inverse_depth", focal_px: float = 500.0) -> GroundHeight | None:
    """Distance of the road plane below camera 1, in units of ``|t| = 1``, with its relative
    1-sigma, or None.

    x1, x2: ``[N, 3]`` normalized inlier points; ``X_2 = R X_1 + t``. Points below the horizon
    (``y > min_y``, camera y down: ``odometry.ground_min_y``) are triangulated; a 3-point RANSAC
    finds the plane whose normal is within ``GROUND_MAX_TILT_DEG`` of the down axis with the most
    support, refined by least squares.

    - ``inverse_depth`` (the default): the plane ``m . X = 1`` (``m = n / d``) is linear in each
      point's inverse depth, ``m . x1 = 1 / z1``; every residual is weighted into pixels of image
      2 (how far the point's match moves per unit of inverse depth), so a far road point, whose
      depth a pixel changes by metres, counts for what it can tell. Inliers are within
      ``GROUND_INLIER_PX`` at ``focal_px``. It is the plane-induced homography ``R + t m^T``
      fitted with ``R, t`` known (Kitt et al., ECMR 2011). Where no plane has ``min_points``
      inliers (at highway speed the near road, whose matches hold the plane to a pixel, is not
      matched) the triangulated fit below is the answer.
    - ``triangulated``: the plane through the triangulated points in 3-D, inliers within
      ``GROUND_INLIER_REL`` of the height, every point weighted alike.
    """
    from epigraph_vo.geometry.epipolar import triangulate_depths

    rng = rng or np.random.default_rng(0)
    z1, z2 = triangulate_depths(R, t, x1, x2)
    if method == "inverse_depth":
        fit = _height_from_inverse_depth(x1, x2, R, t, z1, rng, min_points, focal_px, min_y)
        if fit is not None:
            return fit
    X = x1 * z1[:, None]
    keep = (z1 > 0) & (z2 > 0) & (x1[:, 1] > min_y)
    X = X[keep]
    if len(X) < min_points:
        return None
    cos_tilt = np.cos(np.radians(GROUND_MAX_TILT_DEG))
    best, best_count = None, 0
    for _ in range(GROUND_RANSAC_ITERS):
        P = X[rng.choice(len(X), 3, replace=False)]
        n = np.cross(P[1] - P[0], P[2] - P[0])
        norm = np.linalg.norm(n)
        if norm < 1e-12:
            continue
        n = n / norm * np.sign(n[1] or 1.0)  # normal pointing down (+y), towards the road
        d = float(n @ P[0])
        if n[1] < cos_tilt or d <= 0:
            continue
        inliers = np.abs(X @ n - d) < GROUND_INLIER_REL * d
        if inliers.sum() > best_count:
            best, best_count = inliers, int(inliers.sum())
    if best is None or best_count < min_points:
        return None
    return _refit_height(X[best])


def _height_from_inverse_depth(x1, x2, R, t, z1, rng, min_points: int,
                               focal_px: float, min_y: float) -> GroundHeight | None:
    """The inverse-depth plane fit of :func:`ground_height_unit`."""
    x1 = np.asarray(x1, dtype=float)
    x2 = np.asarray(x2, dtype=float)
    keep = (x1[:, 1] > min_y) & np.isfinite(z1) & (np.abs(z1) > 1e-9)
    if np.count_nonzero(keep) < min_points:
        return None
    x1, x2, rho = x1[keep], x2[keep], 1.0 / z1[keep]
    # pixels of image 2 per unit of inverse depth: x2 ~ R x1 + rho t
    w = (x1 @ R.T)[:, 2] + rho * t[2]
    gain = focal_px * np.linalg.norm(t[:2] - x2[:, :2] * t[2], axis=1) / np.maximum(np.abs(w), 1e-9)
    cos_tilt = np.cos(np.radians(GROUND_MAX_TILT_DEG))

    def plausible(m: np.ndarray) -> np.ndarray:  # the normal points down, within the tilt
        norm = np.linalg.norm(m, axis=-1)
        return (norm > 1e-9) & (m[..., 1] >= cos_tilt * norm)

    samples = np.stack([rng.choice(len(x1), 3, replace=False) for _ in range(GROUND_RANSAC_ITERS)])
    A, b = x1[samples], rho[samples]  # [I, 3, 3], [I, 3]
    solvable = np.abs(np.linalg.det(A)) > 1e-12
    if not solvable.any():
        return None
    m = np.linalg.solve(A[solvable], b[solvable][..., None])[..., 0]
    m = m[plausible(m)]
    if not len(m):
        return None
    inliers = np.abs(gain[None] * (m @ x1.T - rho[None])) < GROUND_INLIER_PX  # [I, N]
    best = inliers[np.argmax(inliers.sum(1))]
    for _ in range(2):  # weighted least squares on the inliers, then the inliers of that plane
        if np.count_nonzero(best) < min_points:
            return None
        g = gain[best][:, None]
        m_fit = np.linalg.lstsq(x1[best] * g, rho[best] * g[:, 0], rcond=None)[0]
        if not plausible(m_fit):
            return None
        best = np.abs(gain * (x1 @ m_fit - rho)) < GROUND_INLIER_PX
    # the fit's own 1-sigma of |m| (the inverse height), from its residuals in pixels
    A = x1[best] * gain[best][:, None]
    r = A @ m_fit - rho[best] * gain[best]
    dof = max(len(r) - 3, 1)
    norm = float(np.linalg.norm(m_fit))
    u = m_fit / norm
    try:
        var = float(r @ r) / dof * float(u @ np.linalg.solve(A.T @ A, u))
    except np.linalg.LinAlgError:
        return None
    return GroundHeight(1.0 / norm, GROUND_SIGMA_GAIN["inverse_depth"] * float(np.sqrt(max(var, 0.0))) / norm,
                        "inverse_depth")


def _refit_height(P: np.ndarray) -> GroundHeight | None:
    """Least-squares plane through ``P [M, 3]``: its distance from the origin, and that distance's
    1-sigma (the points' spread about the plane over the square root of their number, times the
    gain) over it."""
    c = P.mean(axis=0)
    n = np.linalg.svd(P - c)[2][2]
    n = n * np.sign(n[1] or 1.0)
    d = float(n @ c)
    if d <= 0:
        return None
    sigma = float(np.std((P - c) @ n) / np.sqrt(len(P))) / d
    return GroundHeight(d, GROUND_SIGMA_GAIN["triangulated"] * sigma, "triangulated")
