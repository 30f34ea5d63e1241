"""Scale policies: where the metric length of a monocular translation comes from."""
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
MEASURED_REL_SIGMA_MIN = 0.02  # no length measurement is trusted to better than this share
REGRESSED_REL_SIGMA = 0.1  # the network's regressed magnitude: 1-sigma as a share of it
GATE_SIGMAS = 3.0  # a speed this many sigmas off the filter's is refused ...
MAX_REFUSED = 3  # ... unless it is the 4th in a row: then the filter starts again from it


class GroundHeight(NamedTuple):
    """The road's distance below camera 1 in units of the pair's baseline, its relative 1-sigma
    (the fit's least-squares sigma times its method's ``GROUND_SIGMA_GAIN``), and the method."""

    height: float
    rel_sigma: float
    method: str = "inverse_depth"


LANDMARK_MIN_PARALLAX_DEG = 1.0  # a point's two rays must part by this much for its depth to count
LANDMARK_MIN_POINTS = 8  # relative scale: points seen in both pairs, at least


def relative_length(landmarks: tuple[np.ndarray, np.ndarray], kpts0: np.ndarray, x1: np.ndarray,
                    x2: np.ndarray, R: np.ndarray, t: np.ndarray) -> tuple[float, float] | None:
    """The metric length of a keyframe-to-frame pair from the points it shares with the pair that
    made the keyframe, or None: ``(length, relative 1-sigma)``.

    landmarks: the keyframe's (keypoints in its image, their depths in metres in its camera);
    kpts0 ``[N, 2]``: this pair's keypoints in the keyframe's image (the same detections, so equal
    coordinates are the same point); x1, x2: their normalized points; ``X_2 = R X_1 + t``,
    ``|t| = 1``. Each shared point's depth in metres over its depth with a unit baseline is one
    draw of the length: their median, and the spread of their logs as the 1-sigma. This is how a
    monocular odometry keeps its scale where nothing else measures it (the road out of view, a
    second between frames), up to the drift of that chain.
    """
    kp, depth_m = landmarks
    if len(kp) == 0 or len(kpts0) == 0:
        return None
    index = {tuple(k): i for i, k in enumerate(np.asarray(kp, dtype=np.float32))}
    pairs = [(j, index[tuple(k)]) for j, k in enumerate(np.asarray(kpts0, dtype=np.float32)) if tuple(k) in index]
    if len(pairs) < LANDMARK_MIN_POINTS:
        return None
    mine, theirs = (np.array(c) for c in zip(*pairs))
    t = np.asarray(t, dtype=float)
    z1 = triangulated_depths(x1[mine], x2[mine], R, t / np.linalg.norm(t))
    ratio = depth_m[theirs] / z1
    ratio = ratio[np.isfinite(ratio) & (ratio > 0)]
    if len(ratio) < LANDMARK_MIN_POINTS:
        return None
    logs = np.log(ratio)
    centre = float(np.median(logs))
    return float(np.exp(centre)), float(1.4826 * np.median(np.abs(logs - centre)))


def triangulated_depths(x1: np.ndarray, x2: np.ndarray, R: np.ndarray, t: np.ndarray,
                        camera: int = 1) -> np.ndarray:
    """Depths in camera 1 (or 2) with a unit baseline; NaN where a point is behind either camera
    or its rays part by less than ``LANDMARK_MIN_PARALLAX_DEG``."""
    from epigraph_vo.geometry.epipolar import triangulate_depths

    z1, z2 = triangulate_depths(R, t, x1, x2)
    r1 = np.asarray(x1, dtype=float) @ R.T  # ray 1 in camera 2
    r2 = np.asarray(x2, dtype=float)
    cos = (r1 * r2).sum(1) / (np.linalg.norm(r1, axis=1) * np.linalg.norm(r2, axis=1))
    ok = (z1 > 0) & (z2 > 0) & (cos < np.cos(np.radians(LANDMARK_MIN_PARALLAX_DEG)))
    return np.where(ok, z1 if camera == 1 else z2, np.nan)


class ScalePolicy:
    """The length in metres of the translation between a keyframe and a frame ``dt`` seconds later.

    - ``regressed``: the magnitude the network regresses (the paper's).
    - ``ground_plane``: the road seen in both images, triangulated with a unit baseline, must lie
      ``camera_height_m`` below the camera (the classical monocular car-VO scale cue).
    - ``constant_speed``: ``speed_prior_mps * dt``.
    - ``external``: the latest speed given to :meth:`set_external_speed` (wheel odometry, GNSS).

    ``regressed`` and ``ground_plane`` measure a speed (the length over ``dt``) with a 1-sigma of
    its own, and a Kalman filter on the speed fuses them: between frames the speed may change
    by ``speed_accel_mps2`` per second (1-sigma), so a noisy road fit moves it little and a
    sure one much, and a measurement more than ``GATE_SIGMAS`` off is refused (after
    ``MAX_REFUSED`` refusals in a row the filter restarts from the next one: the motion did
    change). When a policy has no measurement for a frame (a classical solver under
    ``regressed``, too little road under ``ground_plane``, no external speed yet) the filtered
    speed carries on, and before any measurement the prior speed.
    """

    def __init__(self, policy: str, speed_prior_mps: float, camera_height_m: float,
                 speed_accel_mps2: float):
        self.policy = policy
        self.speed_prior_mps = float(speed_prior_mps)
        self.camera_height_m = float(camera_height_m)
        self.speed_accel_mps2 = float(speed_accel_mps2)
        self.reset()

    def set_external_speed(self, speed_mps: float) -> None:
        self._speed, self._var = abs(float(speed_mps)), 0.0

    def reset(self) -> None:
        self._speed: float | None = None  # the filtered (or externally given) speed, m/s
        self._var = 0.0  # its variance, (m/s)^2
        self._stamp: float | None = None  # when it was last predicted to
        self._refused = 0  # measurements refused in a row

    @property
    def speed(self) -> float:
        return self._speed if self._speed is not None else self.speed_prior_mps

    def length(self, dt: float, stamp: float | None = None, regressed: float | None = None,
               ground: GroundHeight | None = None,
               relative: tuple[float, float] | None = None) -> float:
        """Metres travelled in ``dt`` s up to ``stamp`` (s; None: the filter is not moved in time);
        ``ground``: the road's height from :func:`ground_height_unit`; ``relative``: the length and
        its relative 1-sigma from the keyframe's landmarks (:func:`relative_length`), which
        ``ground_plane`` measures with where the road gives nothing."""
        dt = max(float(dt), 0.0)
        measured, rel_sigma = None, None
        if self.policy == "regressed" and regressed is not None and regressed > 0:
            measured, rel_sigma = float(regressed), REGRESSED_REL_SIGMA
        elif self.policy == "ground_plane" and ground is not None and ground.height > 0:
            measured = self.camera_height_m / ground.height
            rel_sigma = ground.rel_sigma
        elif self.policy == "ground_plane" and relative is not None and relative[0] > 0:
            measured, rel_sigma = relative
        if self.policy in ("regressed", "ground_plane"):
            self._predict(stamp)
        if measured is not None and dt <= 0:
            return measured
        if measured is not None:
            self._update(measured / dt, max(rel_sigma, MEASURED_REL_SIGMA_MIN) * measured / dt)
        return self.speed * dt

    def _predict(self, stamp: float | None) -> None:
        if stamp is None:
            return
        if self._stamp is not None and self._speed is not None and stamp > self._stamp:
            self._var += (self.speed_accel_mps2 * (stamp - self._stamp)) ** 2
        self._stamp = stamp if self._stamp is None else max(self._stamp, stamp)

    def _update(self, speed: float, sigma: float) -> None:
        if self._speed is None:
            self._speed, self._var, self._refused = speed, sigma ** 2, 0
            return
        innovation, total = speed - self._speed, self._var + sigma ** 2
        if innovation ** 2 > GATE_SIGMAS ** 2 * total:
            self._refused += 1
            if self._refused > MAX_REFUSED:
                self._speed, self._var, self._refused = speed, sigma ** 2, 0
            return
        gain = self._var / total
        self._speed += gain * innovation
        self._var *= 1.0 - gain
        self._refused = 0


def ground_height_unit(x1: np.ndarray, x2: np.ndarray, R: np.ndarray, t: np.ndarray,
                       rng: np.random.Generator | None = None, min_points: int = 20,
                       method: str = "inverse_depth", focal_px: float = 500.0) -> GroundHeight | None:
    """Distance of the road plane below camera 1, in units of ``|t| = 1``, with its relative
    1-sigma, or None.

    x1, x2: ``[N, 3]`` normalized inlier points; ``X_2 = R X_1 + t``. Points below the horizon
    (``y > 0``, camera y down) are triangulated; a 3-point RANSAC finds the plane whose normal is
    within ``GROUND_MAX_TILT_DEG`` of the down axis with the most support, refined by least squares.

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
        fit = _height_from_inverse_depth(x1, x2, R, t, z1, rng, min_points, focal_px)
        if fit is not None:
            return fit
    X = x1 * z1[:, None]
    keep = (z1 > 0) & (z2 > 0) & (x1[:, 1] > 0.02)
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
                               focal_px: float) -> GroundHeight | None:
    """The inverse-depth plane fit of :func:`ground_height_unit`."""
    x1 = np.asarray(x1, dtype=float)
    x2 = np.asarray(x2, dtype=float)
    keep = (x1[:, 1] > 0.02) & np.isfinite(z1) & (np.abs(z1) > 1e-9)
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
