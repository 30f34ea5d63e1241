"""The road's height from the images themselves: the near road of image 2 aligned with image 1
under the plane-induced homography. It needs no matched point on the road.

At wide baselines the road has no matches: the road that is near in one image is far in the
other, seen two to four times smaller (on the 640x192 tuning drives at 0.5 s, 0-3 matched points
lie on the near road). But the road's texture and its markings are still there to compare. For a
pose ``X_2 = R X_1 + t`` with ``|t| = 1`` and the road ``n . X_1 = d`` below camera 1, a pixel
of image 2 on the road comes from ``K_1 (R + t n^T / d)^-1 K_2^-1`` in image 1. Each candidate
``d`` warps image 1 onto the near road of image 2, and the best normalized cross-correlation
gives the height (as the dense road fit of Song and Chandraker, CVPR 2014, with the pose known).

- The road region is the trapezoid of image 2 below ``min_y`` (``odometry.ground_min_y``)
  and within ``ROAD_HALF_WIDTH_M`` of the camera's track, at the camera height.
- Both images are band-passed (``ROAD_BAND_PX``): the mean brightness and its smooth gradient
  correlate with any warp, and the texture does not.
- Image 1 sees the road ``z_1 / z_2`` times smaller than image 2 (its depths in the two). So
  image 2 is compared at the blur of that shrink (one of ``ROAD_SHRINKS``), or its fine texture,
  which image 1 no longer resolves, drowns the match.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from epigraph_vo.geometry import camera2_centre
from epigraph_vo.odometry.road_plane import GroundHeight

ROAD_HALF_WIDTH_M = 4.0  # the compared road: this far either side of the camera's track
ROAD_BAND_PX = (1.5, 6.0)  # band-pass: a Gaussian of the first sigma minus one of the second, px
ROAD_SHRINKS = (1.0, 1.5, 2.0, 3.0, 4.0)  # image 2 is compared at these blurs (times the band)
ROAD_MAX_SIDE = 640  # images are compared downscaled to this longer side at most (the matcher's)
ROAD_SAMPLES = 6000  # about this many pixels of image 2's road region are compared
ROAD_MIN_SAMPLES = 300  # fewer (a small image, the road out of view): no answer
ROAD_MIN_OVERLAP = 0.5  # a candidate must map this share of the samples inside image 1
ROAD_HEIGHTS = (0.04, 10.0)  # candidate heights in units of the baseline: 0.17-40 m steps at 1.65 m
ROAD_COARSE_STEPS = 48  # log-spaced candidates over ROAD_HEIGHTS, then a finer look at the best
ROAD_FINE_STEPS = 9
ROAD_COARSE_EVERY = 8  # the coarse look compares every this-many-th sample, the fine one all
SHRINK_EVERY = 20  # the shrink of a candidate is the median over every this-many-th sample
ROAD_PITCH_PAIRS = 20  # RoadPitch: the median of this many pairs' motion pitch
ROAD_MIN_NCC = 0.3  # a weaker best correlation is no fit
# The fit's relative 1-sigma. On the seed-56 tuning drive (640x192) under the true pose, the fits
# within 25 % of the truth erred by 1.2 %, 1.5 % and 3.7 % (median |log|) at 1, 5 and 10 frames
# apart: 1.4826 times 3 % covers the wide baselines. The gross errors (none of 30 fits at 1 frame,
# 2 at 5, 5 at 10) are the speed filter's gate to refuse.
ROAD_REL_SIGMA = 0.045
# ... where the best correlation is at least ROAD_SURE_NCC; below it the sigma grows by
# ROAD_SIGMA_PER_NCC per unit of correlation. In the fits of the three tuning drives at 1, 5 and
# 10 frames apart, under the odometry's own poses (1,319 fits), the robust spread of the error is
# 3 % above a peak of 0.7, 5 % at 0.6-0.7, 11 % at 0.4-0.6 and 22 % under 0.4 (where 20-36 % of
# the fits err by more than 25 %): a weak fit nudges the speed filter, a sure one moves it.
ROAD_SURE_NCC = 0.7
ROAD_SIGMA_PER_NCC = 0.5
# The share of fits that are gross errors (more than 25 % off): none from a peak of
# ROAD_NO_GROSS_NCC up, growing by ROAD_GROSS_PER_NCC per unit below it. The same table
# (benchmarks/bench_road_sigma.py on the three tuning drives) has 0 % at 0.6-0.7, 21 % at 0.5-0.6,
# 37 % at 0.4-0.5 and 57 % under 0.4; a gross fit lands anywhere over ROAD_HEIGHTS.
ROAD_NO_GROSS_NCC = 0.65
ROAD_GROSS_PER_NCC = 1.9  # (0.67 at ROAD_MIN_NCC)


def ground_height_direct(image1: np.ndarray, image2: np.ndarray, K1: np.ndarray, K2: np.ndarray,
                         R: np.ndarray, t: np.ndarray, *, min_y: float, camera_height_m: float,
                         pitch_deg: float = 0.0) -> GroundHeight | None:
    """Distance of the road plane below camera 1 in units of ``|t| = 1``, from the two grayscale
    images, or None where the road region is too small or nothing correlates.

    The road's normal is the camera's down axis pitched by ``pitch_deg`` (positive: the camera
    looks down; the odometry gives :class:`RoadPitch`'s); ``camera_height_m`` only sizes the road
    region.
    """
    import cv2

    t = np.asarray(t, dtype=float)
    norm = np.linalg.norm(t)
    if norm <= 0 or image1.ndim != 2 or image2.ndim != 2:
        return None
    t = t / norm
    (image1, K1), (image2, K2) = (_at_most(cv2, image, K, ROAD_MAX_SIDE) for image, K in ((image1, K1), (image2, K2)))
    down = _normal(np.radians(pitch_deg))  # the road's normal in camera 1
    p2, x2 = _road_pixels(image2.shape, K2, down, min_y, camera_height_m)
    if len(p2) < ROAD_MIN_SAMPLES:
        return None
    g1 = _band(cv2, image1)
    g2 = np.stack([_sample(cv2, _band(cv2, _shrunk(cv2, image2, f)), (p2[:, :2] + 0.5) / f - 0.5)
                   for f in ROAD_SHRINKS])  # [S, M]: image 2's road at each blur
    K2_inv = np.linalg.inv(K2)
    log_shrinks = np.log(np.array(ROAD_SHRINKS))

    def scores(log_d: np.ndarray, pitch: np.ndarray, every: int) -> np.ndarray:
        """The correlation of image 1 warped onto every ``every``-th sample of image 2's road, per
        candidate height and pitch (rad)."""
        d = np.exp(log_d)
        n = _normal(pitch)  # [C, 3]
        p2s, x2s, g2s = p2[::every], x2[::every], g2[:, ::every]
        H = R[None] + t[None, :, None] * n[:, None, :] / d[:, None, None]  # X_2 = H X_1
        singular = np.abs(np.linalg.det(H)) < 1e-9  # the plane through camera 2 (d = -n . R^T t)
        H[singular] = np.eye(3)
        P = K1[None] @ np.linalg.inv(H) @ K2_inv[None]  # [C, 3, 3]: pixel of image 2 -> image 1
        q = p2s[None] @ P.transpose(0, 2, 1)  # [C, M, 3]
        w = q[..., 2]
        ok = w > 1e-9
        uv = q[..., :2] / np.where(ok, w, 1.0)[..., None]
        ok &= (uv[..., 0] >= 0) & (uv[..., 0] <= g1.shape[1] - 1) & (uv[..., 1] >= 0) & (uv[..., 1] <= g1.shape[0] - 1)
        a = _sample(cv2, g1, np.where(ok[..., None], uv, 0.0).reshape(-1, 2)).reshape(ok.shape)
        Rn = n @ R.T  # [C, 3]: the road in camera 2, Rn . X_2 = d + t . Rn
        h2 = d + Rn @ t  # the road below camera 2, per candidate
        # how much smaller image 1 sees the road: depth in camera 1 over depth in camera 2, at the
        # road points of every SHRINK_EVERY-th sample (X_1 = R^T (X_2 - t))
        xs = x2s[::SHRINK_EVERY]
        X2 = xs[None] * (np.maximum(h2, 1e-9)[:, None] / np.maximum(Rn @ xs.T, 1e-9))[..., None]
        shrink = np.median(((X2 - t) @ R[:, 2]) / X2[..., 2], axis=1)
        level = np.abs(log_shrinks[None] - np.log(np.maximum(shrink, 1e-9))[:, None]).argmin(1)
        b = g2s[level]  # [C, M]
        ok &= ((h2 > 0) & ~singular)[:, None]
        return np.where(ok.mean(axis=1) >= ROAD_MIN_OVERLAP, _ncc(a, b, ok), -1.0)

    p0 = np.radians(pitch_deg)
    lo, hi = np.log(ROAD_HEIGHTS)
    coarse = np.linspace(lo, hi, ROAD_COARSE_STEPS)
    coarse_scores = scores(coarse, np.full_like(coarse, p0), ROAD_COARSE_EVERY)
    best = int(np.argmax(coarse_scores))
    if coarse_scores[best] < ROAD_MIN_NCC or best in (0, len(coarse) - 1):  # none, or out of range
        return None
    step = coarse[1] - coarse[0]
    fine = np.linspace(coarse[best] - step, coarse[best] + step, ROAD_FINE_STEPS)
    fine_scores = scores(fine, np.full_like(fine, p0), 1)
    k = int(np.argmax(fine_scores))
    log_d = fine[k]
    if 0 < k < len(fine) - 1:  # the parabola's vertex through the best and its two neighbours
        s0, s1, s2 = fine_scores[k - 1:k + 2]
        curvature = s0 - 2 * s1 + s2
        if curvature < 0:
            log_d += 0.5 * (s0 - s2) / curvature * (fine[1] - fine[0])
    peak = float(fine_scores[k])
    return GroundHeight(float(np.exp(log_d)), _rel_sigma(peak), "direct", peak, _gross_share(peak))


def _rel_sigma(peak: float) -> float:
    """The aligned fit's relative 1-sigma at its best correlation ``peak``."""
    return ROAD_REL_SIGMA + ROAD_SIGMA_PER_NCC * max(ROAD_SURE_NCC - peak, 0.0)


def _gross_share(peak: float) -> float:
    """The share of aligned fits with best correlation ``peak`` that are gross errors."""
    return ROAD_GROSS_PER_NCC * max(ROAD_NO_GROSS_NCC - peak, 0.0)


def motion_pitch_deg(R: np.ndarray, t: np.ndarray) -> float:
    """The pitch (deg, positive: the camera looks down) of the road under a camera that moved
    along it: the normal perpendicular to camera 2's centre seen from camera 1 (``-R^T t``), the
    nearest such to the camera's down axis. Forward and reversing alike; NaN without motion."""
    c = camera2_centre(R, t)
    norm = float(np.linalg.norm(c))
    if not np.isfinite(norm) or norm == 0:
        return float("nan")  # no motion, no direction
    c = c / norm
    n = np.array([0.0, 1.0, 0.0]) - c[1] * c
    return float(np.degrees(np.arctan2(n[2], n[1])))


class RoadPitch:
    """The camera's pitch over the road, from the directions it moved in: the median of the last
    ``ROAD_PITCH_PAIRS`` pairs' :func:`motion_pitch_deg`. A car's camera is mounted at a pitch of
    its own (a degree on KITTI's), and a degree is 15 cm of road height 8 m ahead; the renders'
    cameras are level. The median rides over a pair's error in the direction of ``t`` and follows
    a change of slope within the window."""

    def __init__(self):
        self._pitches: deque[float] = deque(maxlen=ROAD_PITCH_PAIRS)

    def add(self, R: np.ndarray, t: np.ndarray) -> None:
        pitch = motion_pitch_deg(R, t)
        if np.isfinite(pitch):
            self._pitches.append(pitch)

    def clear(self) -> None:
        self._pitches.clear()

    @property
    def pitch_deg(self) -> float:
        """0 (level) before any pair."""
        return float(np.median(self._pitches)) if self._pitches else 0.0


def _normal(pitch):
    """The road's normal in a camera pitched down by ``pitch`` rad (scalar: [3]; array: [C, 3])."""
    pitch = np.asarray(pitch, dtype=float)
    return np.stack([np.zeros_like(pitch), np.cos(pitch), np.sin(pitch)], axis=-1)


def _road_pixels(shape, K: np.ndarray, n: np.ndarray, min_y: float, camera_height_m: float):
    """About ``ROAD_SAMPLES`` pixels of the near road in an image of ``shape`` ([M, 3] homogeneous
    pixels, [M, 3] normalized points): below ``min_y`` and within ``ROAD_HALF_WIDTH_M`` of the
    camera's track on a road ``camera_height_m`` below it."""
    h, w = shape[:2]
    region = h * w * 0.3
    stride = max(1, int(round(np.sqrt(region / ROAD_SAMPLES))))
    v, u = np.mgrid[0:h:stride, 0:w:stride]
    p = np.stack([u.ravel(), v.ravel(), np.ones(u.size)], axis=1).astype(float)
    x = p @ np.linalg.inv(K).T
    down = x @ n  # > 0 below the horizon (n: camera 1's, near enough camera 2's to size the region)
    lateral = np.abs(x[:, 0]) * camera_height_m / np.maximum(down, 1e-9)
    keep = (x[:, 1] > min_y) & (down > 0) & (lateral < ROAD_HALF_WIDTH_M)
    return p[keep], x[keep]


def _at_most(cv2, image: np.ndarray, K: np.ndarray, side: int) -> tuple[np.ndarray, np.ndarray]:
    """The image downscaled so its longer side is at most ``side`` px (the matcher's
    ``working_size``), and its intrinsics."""
    from epigraph_vo.matching.base import working_size

    h, w = image.shape[:2]
    h2, w2 = working_size(h, w, side)
    if (h2, w2) == (h, w):
        return image, np.asarray(K, dtype=float)
    small = cv2.resize(image, (w2, h2), interpolation=cv2.INTER_AREA)
    sx, sy = small.shape[1] / w, small.shape[0] / h  # pixel centres: u' + 0.5 = (u + 0.5) s
    S = np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5], [0.0, 0.0, 1.0]])
    return small, S @ np.asarray(K, dtype=float)


def _band(cv2, image: np.ndarray) -> np.ndarray:
    """The image band-passed between the two sigmas of ``ROAD_BAND_PX``, as float32."""
    f = image.astype(np.float32)
    return cv2.GaussianBlur(f, (0, 0), ROAD_BAND_PX[0]) - cv2.GaussianBlur(f, (0, 0), ROAD_BAND_PX[1])


def _shrunk(cv2, image: np.ndarray, factor: float) -> np.ndarray:
    """The image made ``factor`` times smaller (area-averaged): the band of a smaller image is
    the band of the image blurred by that factor, at a small share of the cost."""
    if factor == 1.0:
        return image
    h, w = image.shape[:2]
    return cv2.resize(image, (max(1, round(w / factor)), max(1, round(h / factor))), interpolation=cv2.INTER_AREA)


def _sample(cv2, image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``image`` at ``uv [M, 2]`` pixels."""
    m = len(uv)
    width = min(max(m, 1), 4096)  # remap's maps are images: each side under 32767
    rows = -(-m // width)
    grid = np.zeros((rows * width, 2), dtype=np.float32)
    grid[:m] = uv
    grid = grid.reshape(rows, width, 2)
    out = cv2.remap(image, grid[..., 0], grid[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1)[:m]


def _ncc(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Normalized cross-correlation of the rows of ``a`` and ``b [C, M]`` over ``mask``'s samples."""
    w = mask.astype(np.float64)
    n = np.maximum(w.sum(1), 1.0)
    ma, mb = (a * w).sum(1) / n, (b * w).sum(1) / n
    da, db = (a - ma[:, None]) * w, (b - mb[:, None]) * w
    denom = np.sqrt((da * da).sum(1) * (db * db).sum(1))
    return np.where(denom > 0, (da * db).sum(1) / np.where(denom > 0, denom, 1.0), -1.0)
