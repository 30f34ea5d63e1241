"""The correspondence simulator: matches with exact ground truth, the network's training data when
there are no images.

One pair is drawn in five steps (:meth:`CorrespondenceSimulator.sample`):

1. a relative motion: a car on a street as in KITTI (:class:`KittiMotion`), or a free 6-DoF
   motion for aerial and handheld cameras (:class:`GeneralMotion`);
2. scene points, by casting rays through random pixels of image 1 into a scene: a street
   (:class:`StreetScene`: road below the camera, facades at the sides, far points, occluders) or a
   free-depth scene (:class:`FreeScene`), keeping those that image 2 sees too;
3. true matches: both projections with Gaussian pixel noise;
4. outliers of three kinds (:class:`OutlierModel`): uniform, near misses and shifts along repeated
   structure (a consistent 3-D displacement, like the next window along a facade);
5. confidence scores from two overlapping Beta distributions (inliers higher on average).

Frames follow ``CONVENTIONS.md``: camera optical frame (x right, y down, z forward); ``T_rel`` is
the pose of camera 2 in camera 1; points map as ``X_2 = R X_1 + t`` with ``(R, t) = inv(T_rel)``.
Every draw comes from one ``numpy.random.Generator``, so a seed fixes the pair.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from epigraph_vo.data.pairs import PairSample
from epigraph_vo.errors import EpigraphError

# KITTI odometry sequence 00, camera 0: fx fy cx cy at 1241x376 px.
KITTI_INTRINSICS = (718.856, 718.856, 607.1928, 185.2157)
KITTI_IMAGE_SIZE = (1241, 376)
OUTLIER_KINDS = ("uniform", "near_miss", "repeated")
_MIN_DEPTH_M = 0.5  # points closer than this to camera 2 are treated as not seen
_MAX_TRIES = 8


class SimulatorError(EpigraphError):
    """Simulator settings that cannot produce a pair (no overlap, bad ranges)."""


def kitti_intrinsics(width: int, height: int) -> np.ndarray:
    """KITTI 00's ``K`` ``[3, 3]`` scaled to ``width x height`` px (pixel centres kept)."""
    sx, sy = width / KITTI_IMAGE_SIZE[0], height / KITTI_IMAGE_SIZE[1]
    fx, fy, cx, cy = KITTI_INTRINSICS
    return np.array([[fx * sx, 0.0, (cx + 0.5) * sx - 0.5],
                     [0.0, fy * sy, (cy + 0.5) * sy - 0.5],
                     [0.0, 0.0, 1.0]])


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation ``[3, 3]`` by ``angle`` radians about the unit ``axis`` (Rodrigues)."""
    x, y, z = axis
    W = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * W + (1.0 - math.cos(angle)) * W @ W


def _yaw_pitch_roll(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """``R_y(yaw) R_x(pitch) R_z(roll)`` ``[3, 3]``, optical frame (y down: yaw turns the car)."""
    cy, sy, cp, sp, cr, sr = (math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch),
                              math.cos(roll), math.sin(roll))
    return np.array([[cy * cr + sy * sp * sr, -cy * sr + sy * sp * cr, sy * cp],
                     [cp * sr, cp * cr, -sp],
                     [-sy * cr + cy * sp * sr, sy * sr + cy * sp * cr, cy * cp]])


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _pose(R: np.ndarray, c: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, c
    return T


# ---------------------------------------------------------------------------------------------
# 1. Motions: the pose of camera 2 in camera 1


@dataclass
class KittiMotion:
    """A car-mounted camera: forward travel, yaw in turns, small pitch and roll.

    Per frame of spacing the car moves ``forward_m`` metres and, in a turn, yaws by
    ``yaw_rate_deg``; a pair ``d`` frames apart scales both by ``d``. The camera centre moves
    along the chord of the arc (direction at half the yaw).
    """

    forward_m: Sequence[float] = (0.5, 2.0)
    turn_prob: float = 0.3
    yaw_rate_deg: Sequence[float] = (1.0, 4.0)
    straight_yaw_deg: float = 0.3
    max_yaw_deg: float = 35.0
    pitch_roll_deg: float = 0.5
    spacings: Sequence[int] = (1,)

    def sample(self, rng: np.random.Generator,
               spacing: int | None = None) -> tuple[np.ndarray, int]:
        """``(T_rel [4, 4] metric, d)``."""
        d = int(spacing if spacing is not None else self.spacings[rng.integers(len(self.spacings))])
        if rng.random() < self.turn_prob:
            yaw = math.copysign(rng.uniform(*self.yaw_rate_deg) * d, rng.random() - 0.5)
        else:
            yaw = rng.normal(0.0, self.straight_yaw_deg) * math.sqrt(d)
        yaw = math.radians(float(np.clip(yaw, -self.max_yaw_deg, self.max_yaw_deg)))
        pitch, roll = np.radians(rng.normal(0.0, self.pitch_roll_deg, size=2))
        R = _yaw_pitch_roll(yaw, float(pitch), float(roll))
        s = rng.uniform(*self.forward_m) * d
        c = s * np.array([math.sin(yaw / 2), 0.0, math.cos(yaw / 2)])
        c += rng.normal(0.0, 0.02, size=3) * np.array([1.0, 1.0, 0.0]) * math.sqrt(d)  # sway, bumps
        return _pose(R, c), d


@dataclass
class GeneralMotion:
    """Free 6-DoF motion (aerial, handheld): a random rotation axis and angle up to
    ``max_rotation_deg``, a translation in any direction with ``|t|`` in ``baseline_m``."""

    max_rotation_deg: float = 30.0
    baseline_m: Sequence[float] = (0.1, 2.0)

    def sample(self, rng: np.random.Generator,
               spacing: int | None = None) -> tuple[np.ndarray, int]:
        """``(T_rel [4, 4] metric, 1)``; ``spacing`` does not apply to free motion."""
        R = _axis_angle(_unit(rng), math.radians(rng.uniform(0.0, self.max_rotation_deg)))
        return _pose(R, _unit(rng) * rng.uniform(*self.baseline_m)), 1


# ---------------------------------------------------------------------------------------------
# 2. Scenes: the depth seen through each pixel of image 1


@dataclass
class StreetScene:
    """A street seen from a car: the road plane ``camera_height_m`` below the camera, facades
    parallel to the driving direction at both sides, far points where a ray hits neither, and a
    share ``clutter_prob`` of points on occluders (parked cars, poles) before them."""

    camera_height_m: float = 1.65
    half_width_m: Sequence[float] = (4.0, 12.0)
    depth_m: Sequence[float] = (3.0, 80.0)
    clutter_prob: float = 0.15
    # Repeated structure (windows) repeats along the street (z) and between floors (y).
    repeat_axes = (np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]))

    def depths(self, rng: np.random.Generator, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Rays ``(x, y, 1) = K^-1 [u, v, 1]``, ``x, y [M]`` -> depths ``[M]``, metres along z."""
        dmin, dmax = self.depth_m
        wl, wr = rng.uniform(*self.half_width_m, size=2)
        with np.errstate(divide="ignore"):  # rays parallel to a plane never reach it: inf
            road = np.where(y > 0, self.camera_height_m, np.inf) / np.abs(y)
            facade = np.where(x > 0, wr, wl) / np.abs(x)
        z = np.minimum(np.minimum(road, facade), rng.uniform(0.5 * dmax, dmax, size=len(x)))
        clutter = rng.random(len(x)) < self.clutter_prob
        z[clutter] = rng.uniform(dmin, np.maximum(z[clutter], dmin))
        return np.clip(z, dmin, dmax)


@dataclass
class FreeScene:
    """Depths log-uniform in ``depth_m``: no structure assumed (aerial, handheld)."""

    depth_m: Sequence[float] = (3.0, 80.0)
    repeat_axes = (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))

    def depths(self, rng: np.random.Generator, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Rays ``(x, y, 1)``, ``x, y [M]`` -> depths ``[M]`` in metres along z."""
        lo, hi = np.log(self.depth_m[0]), np.log(self.depth_m[1])
        return np.exp(rng.uniform(lo, hi, size=len(x)))


class Setting(NamedTuple):
    """A motion model and the scene it moves through: ``("kitti", KittiMotion, StreetScene)``."""

    name: str
    motion: KittiMotion | GeneralMotion
    scene: StreetScene | FreeScene


# ---------------------------------------------------------------------------------------------
# 4. and 5. Outliers and confidence


@dataclass
class OutlierModel:
    """Wrong matches of three kinds, drawn with proportions ``mix`` (uniform, near miss, repeated).

    near miss: the true match moved ``near_miss_px`` pixels in a random direction (local mismatch);
    repeated: the point moved by one period of repeated structure, a displacement of
    ``repeat_period_m`` metres shared by all such outliers of the pair, then projected.
    """

    mix: Sequence[float] = (0.4, 0.3, 0.3)
    near_miss_px: Sequence[float] = (5.0, 40.0)
    repeat_period_m: Sequence[float] = (1.5, 4.0)

    def kinds(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``[n]`` kind index into :data:`OUTLIER_KINDS`."""
        p = np.asarray(self.mix, dtype=float)
        return np.searchsorted(np.cumsum(p / p.sum())[:-1], rng.random(n), side="right")

    def near_miss(self, rng: np.random.Generator, u: np.ndarray, v: np.ndarray):
        """Pixels ``u, v [M]`` -> ``(u, v)`` moved by ``near_miss_px`` in random directions."""
        a = rng.uniform(0.0, 2 * np.pi, size=len(u))
        r = rng.uniform(*self.near_miss_px, size=len(u))
        return u + r * np.cos(a), v + r * np.sin(a)

    def repeat_shift(self, rng: np.random.Generator, axes: tuple) -> np.ndarray:
        """One ``[3]`` displacement in camera 1, metres, in the plane of the repeated structure."""
        phi = rng.uniform(0.0, 2 * np.pi)
        direction = math.cos(phi) * axes[0] + math.sin(phi) * axes[1]
        return rng.uniform(*self.repeat_period_m) * direction


@dataclass
class ConfidenceModel:
    """Matcher confidence: ``Beta(*inlier)`` for true matches, ``Beta(*outlier)`` for wrong ones."""

    inlier: Sequence[float] = (5.0, 2.0)
    outlier: Sequence[float] = (2.0, 4.0)

    def sample(self, rng: np.random.Generator, is_inlier: np.ndarray) -> np.ndarray:
        """``[N]`` bool -> ``[N]`` confidences in ``[0, 1]``."""
        conf = np.empty(len(is_inlier))
        n_in = int(np.count_nonzero(is_inlier))
        # two scalar-parameter draws: several times faster than one with per-element parameters
        conf[is_inlier] = rng.beta(*self.inlier, size=n_in)
        conf[~is_inlier] = rng.beta(*self.outlier, size=len(is_inlier) - n_in)
        return conf


# ---------------------------------------------------------------------------------------------
# The simulator


class CorrespondenceSimulator:
    """Draws :class:`PairSample` s with ``inlier`` masks (see the module docstring for the steps).

    K: ``[3, 3]`` intrinsics of both images; image_size: ``(width, height)`` px;
    settings: ``[(probability, Setting)]``; outlier_range: ``(min, max)`` of the per-pair
    outlier ratio; noise_px: ``(min, max)`` of the per-pair pixel noise sigma.
    """

    def __init__(self, K: np.ndarray, image_size: Sequence[int], n_matches: int,
                 settings: Sequence[tuple[float, Setting]], outliers: OutlierModel,
                 confidence: ConfidenceModel, outlier_range: Sequence[float] = (0.0, 0.9),
                 noise_px: Sequence[float] = (0.5, 1.0)):
        self.K = np.asarray(K, dtype=float).reshape(3, 3)
        self.size = (int(image_size[0]), int(image_size[1]))
        self._f, self._c = tuple(self.K[[0, 1], [0, 1]]), tuple(self.K[:2, 2])
        self.n_matches = int(n_matches)
        self.settings = [s for _, s in settings]
        p = np.array([w for w, _ in settings], dtype=float)
        self.setting_p = p / p.sum()
        self.outliers, self.confidence = outliers, confidence
        self.outlier_range, self.noise_px = tuple(outlier_range), tuple(noise_px)
        if not 0.0 <= self.outlier_range[0] <= self.outlier_range[1] < 1.0:
            raise SimulatorError(f"outlier ratio range {self.outlier_range} must lie in [0, 1)")

    # -- public --------------------------------------------------------------------------------

    def sample(self, rng: np.random.Generator, outlier_ratio: float | None = None,
               spacing: int | None = None, setting: str | None = None) -> PairSample:
        """One pair of ``n_matches`` matches; ``outlier_ratio``, ``spacing`` (frames) and
        ``setting`` (``"kitti"`` or ``"general"``) override the configured draws."""
        s = self._setting(rng, setting)
        for _ in range(_MAX_TRIES):  # a motion without enough overlap is redrawn
            T_rel, d = s.motion.sample(rng, spacing)
            R, t = T_rel[:3, :3].T, -T_rel[:3, :3].T @ T_rel[:3, 3]  # X_2 = R X_1 + t
            points = self._visible_points(rng, s.scene, R, t, self.n_matches)
            if points is not None:
                break
        else:
            raise SimulatorError(f"{s.name}: no motion in {_MAX_TRIES} tries left "
                                 f"{self.n_matches} points visible in both images")
        ratio = rng.uniform(*self.outlier_range) if outlier_ratio is None else float(outlier_ratio)
        if not 0.0 <= ratio < 1.0:
            raise SimulatorError(f"outlier ratio {ratio} must lie in [0, 1)")
        return self._pair(rng, s, R, t, points, T_rel, ratio, d)

    def pair(self, seed: int, index: int, **overrides) -> PairSample:
        """The ``index``-th pair of stream ``seed``: random access, the same on every call."""
        return self.sample(np.random.default_rng([int(seed), int(index)]), **overrides)

    def pairs(self, n: int, seed: int, **overrides) -> list[PairSample]:
        """``[pair(seed, i) for i in range(n)]``."""
        return [self.pair(seed, i, **overrides) for i in range(n)]

    # -- steps ---------------------------------------------------------------------------------

    def _setting(self, rng: np.random.Generator, name: str | None) -> Setting:
        if name is None:
            i = np.searchsorted(np.cumsum(self.setting_p)[:-1], rng.random(), side="right")
            return self.settings[int(i)]
        for s in self.settings:
            if s.name == name:
                return s
        raise SimulatorError(f"no simulator setting '{name}' (have: "
                             f"{', '.join(s.name for s in self.settings)})")

    # Arrays here are rows (``[3, M]`` points, ``[4, M]`` pixels u1 v1 u2 v2): numpy is several
    # times faster on contiguous rows than on ``[M, 3]`` columns with broadcasting.

    def _random_pixels(self, rng: np.random.Generator, m: int) -> tuple[np.ndarray, np.ndarray]:
        """``(u [m], v [m])`` uniform over the image."""
        w, h = self.size
        return rng.uniform(0, w - 1, m), rng.uniform(0, h - 1, m)

    def _project(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Camera points ``[3, M]`` -> ``(u [M], v [M], seen [M] bool)`` in pixels."""
        (fx, fy), (cx, cy), (w, h) = self._f, self._c, self.size
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_z = 1.0 / X[2]
            u = X[0] * inv_z * fx + cx
            v = X[1] * inv_z * fy + cy
        seen = (X[2] > _MIN_DEPTH_M) & (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
        return u, v, seen

    def _visible_points(self, rng, scene, R: np.ndarray, t: np.ndarray, n: int):
        """``n`` points seen by both cameras: ``(X1 [3, n] in camera 1, px [4, n])``, or None
        when the views barely overlap."""
        (fx, fy), (cx, cy) = self._f, self._c
        kept, have, frac = [], 0, 0.75  # a first guess of the share seen
        for _ in range(_MAX_TRIES):
            m = int(1.2 * (n - have) / frac) + 16
            u1, v1 = self._random_pixels(rng, m)
            x, y = (u1 - cx) / fx, (v1 - cy) / fy  # rays (x, y, 1)
            z = scene.depths(rng, x, y)
            X1 = np.stack([x * z, y * z, z])
            u2, v2, seen = self._project(R @ X1 + t[:, None])
            kept.append((X1[:, seen], np.stack([u1, v1, u2, v2])[:, seen]))
            have += kept[-1][0].shape[1]
            if have >= n:
                return tuple(np.concatenate(a, axis=1)[:, :n] for a in zip(*kept))
            frac = seen.mean()
            if frac < 0.02:
                return None
        return None

    def _pair(self, rng, s: Setting, R, t, points, T_rel, ratio: float, d: int) -> PairSample:
        X1, px = points
        n = X1.shape[1]
        n_out = int(round(ratio * n))
        is_inlier = np.arange(n) >= n_out
        kinds = self._outliers(rng, s, R, t, X1[:, :n_out], px[:, :n_out],
                               self.outliers.kinds(rng, n_out))
        sigma = rng.uniform(*self.noise_px)
        px += sigma * rng.standard_normal(px.shape, dtype=np.float32)  # float32: 2x faster draws
        conf = self.confidence.sample(rng, is_inlier)
        order = rng.permutation(n)  # no position carries the label
        kp = np.ascontiguousarray(px[:, order].T, dtype=np.float32)
        info = {"setting": s.name, "spacing": d, "outlier_ratio": n_out / max(n, 1),
                "noise_px": float(sigma),
                "outlier_kinds": dict(zip(OUTLIER_KINDS, np.bincount(kinds, minlength=3).tolist()))}
        return PairSample(kp[:, :2], kp[:, 2:], conf[order], self.K, self.K, T_rel,
                          is_inlier[order], info)

    def _outliers(self, rng, s: Setting, R, t, X1, px, kinds) -> np.ndarray:
        """Turn the true matches ``px [4, M]`` (a view, changed in place) of points ``X1 [3, M]``
        into outliers of ``kinds [M]``; returns the kinds as finally drawn."""
        uni, near, rep = (kinds == 0), (kinds == 1), (kinds == 2)
        k = int(uni.sum())
        px[0, uni], px[1, uni] = self._random_pixels(rng, k)
        px[2, uni], px[3, uni] = self._random_pixels(rng, k)
        shift = self.outliers.repeat_shift(rng, s.scene.repeat_axes)
        u, v, seen = self._project(R @ (X1[:, rep] + shift[:, None]) + t[:, None])
        rep_idx = np.flatnonzero(rep)
        px[2, rep_idx[seen]], px[3, rep_idx[seen]] = u[seen], v[seen]
        near[rep_idx[~seen]] = True  # a shift that leaves image 2 becomes a near miss
        u, v = self.outliers.near_miss(rng, px[2, near], px[3, near])
        w, h = self.size
        px[2, near], px[3, near] = np.clip(u, 0, w - 1), np.clip(v, 0, h - 1)
        return np.where(near, 1, kinds)


# SimulatorConfig list fields and their lengths: (lo, hi) ranges, Beta (a, b), the outlier mix
_LIST_LENGTHS = {"image_size": 2, "outlier_mix": 3, "near_miss_px": 2, "repeat_period_m": 2,
                 "pixel_noise_px": 2, "forward_m": 2, "yaw_rate_deg": 2, "street_half_width_m": 2,
                 "depth_m": 2, "general_baseline_m": 2, "conf_inlier": 2, "conf_outlier": 2}
_RANGES = {k for k, n in _LIST_LENGTHS.items() if n == 2} - {"image_size", "conf_inlier",
                                                              "conf_outlier"}


def _check(cfg) -> None:
    """One-line errors for list settings of the wrong length or order (``sim.<key>``)."""
    for key, n in _LIST_LENGTHS.items():
        value = getattr(cfg, key)
        if len(value) != n or not all(isinstance(v, (int, float)) for v in value):
            raise SimulatorError(f"sim.{key}: expected {n} numbers, got {value!r}")
        if key in _RANGES and value[0] > value[1]:
            raise SimulatorError(f"sim.{key}: range [{value[0]}, {value[1]}] is reversed")
    if cfg.intrinsics and len(cfg.intrinsics) != 4:
        raise SimulatorError(f"sim.intrinsics: expected fx fy cx cy or [], got {cfg.intrinsics!r}")
    if not cfg.spacings or any(int(d) != d or d < 1 for d in cfg.spacings):
        raise SimulatorError(f"sim.spacings: expected frame gaps >= 1, got {cfg.spacings!r}")
    if cfg.n_matches < 8:
        raise SimulatorError(f"sim.n_matches: need at least 8, got {cfg.n_matches}")


def make_simulator(cfg) -> CorrespondenceSimulator:
    """The simulator of a :class:`epigraph_vo.config.SimulatorConfig` (checked first)."""
    _check(cfg)
    w, h = cfg.image_size
    K = kitti_intrinsics(w, h) if not cfg.intrinsics else np.array(
        [[cfg.intrinsics[0], 0, cfg.intrinsics[2]], [0, cfg.intrinsics[1], cfg.intrinsics[3]],
         [0, 0, 1.0]])
    kitti = Setting("kitti", KittiMotion(cfg.forward_m, cfg.turn_prob, cfg.yaw_rate_deg,
                                         cfg.straight_yaw_deg, cfg.max_yaw_deg, cfg.pitch_roll_deg,
                                         cfg.spacings),
                    StreetScene(cfg.camera_height_m, cfg.street_half_width_m, cfg.depth_m,
                                cfg.clutter_prob))
    general = Setting("general", GeneralMotion(cfg.general_rotation_deg, cfg.general_baseline_m),
                      FreeScene(cfg.depth_m))
    modes = {"kitti": [(1.0, kitti)], "general": [(1.0, general)],
             "mixed": [(1.0 - cfg.general_fraction, kitti), (cfg.general_fraction, general)]}
    if cfg.mode not in modes:
        raise SimulatorError(f"simulator mode '{cfg.mode}' unknown (kitti | general | mixed)")
    return CorrespondenceSimulator(
        K, (w, h), cfg.n_matches, modes[cfg.mode],
        OutlierModel(cfg.outlier_mix, cfg.near_miss_px, cfg.repeat_period_m),
        ConfidenceModel(cfg.conf_inlier, cfg.conf_outlier),
        (cfg.outlier_min, cfg.outlier_max), cfg.pixel_noise_px)


__all__ = ["CorrespondenceSimulator", "make_simulator", "kitti_intrinsics", "KittiMotion",
           "GeneralMotion", "StreetScene", "FreeScene", "Setting", "OutlierModel",
           "ConfidenceModel", "SimulatorError", "OUTLIER_KINDS", "KITTI_INTRINSICS"]
