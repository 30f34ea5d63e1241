"""The matcher interface: ``match(img0, img1) -> Matches``, with features cached per frame.

A :class:`Matcher` splits matching into a per-frame step (``_extract``: keypoints and descriptors,
or LoFTR's backbone maps) and a per-pair step (``_match_features``). ``match_frames`` keys the
per-frame step by a frame id in a small LRU, so a video frame is described once, not once per pair.

Every matcher may describe frames downscaled (``max_side``: the longer side at most that many
pixels): detection and matching run on the small image, and the matches are mapped back to pixels
of the original image, so callers and the intrinsics ``K`` never see the working size.
"""
from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Hashable

import numpy as np

from epigraph_vo.errors import EpigraphError


class MatchingError(EpigraphError):
    """An image a matcher cannot use, or a matcher backend that is missing."""


@dataclass
class Matches:
    """Correspondences between two images, in pixels of the original images.

    kpts0: ``[N, 2]`` float32 ``(u, v)`` in image 0; kpts1: ``[N, 2]`` in image 1;
    conf: ``[N]`` float32 in ``[0, 1]``, higher is more reliable.
    """

    kpts0: np.ndarray
    kpts1: np.ndarray
    conf: np.ndarray

    def __post_init__(self):
        self.kpts0 = np.asarray(self.kpts0, dtype=np.float32).reshape(-1, 2)
        self.kpts1 = np.asarray(self.kpts1, dtype=np.float32).reshape(-1, 2)
        self.conf = np.asarray(self.conf, dtype=np.float32).reshape(-1)
        if not (len(self.kpts0) == len(self.kpts1) == len(self.conf)):
            raise ValueError(f"Matches: lengths differ ({len(self.kpts0)}, {len(self.kpts1)}, "
                             f"{len(self.conf)})")

    def __len__(self) -> int:
        return len(self.kpts0)

    def subset(self, idx) -> "Matches":
        return Matches(self.kpts0[idx], self.kpts1[idx], self.conf[idx])

    def top(self, n: int) -> "Matches":
        """The ``n`` most confident matches (all of them when ``n <= 0`` or ``n >= len``)."""
        if n <= 0 or len(self) <= n:
            return self
        return self.subset(np.sort(np.argsort(-self.conf, kind="stable")[:n]))


def to_gray(img: np.ndarray) -> np.ndarray:
    """``[H, W]`` or ``[H, W, 3|4]`` (BGR/BGRA, as cv2 reads) -> ``[H, W]`` uint8 grayscale."""
    img = np.asarray(img)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim == 3 and img.shape[2] in (3, 4):
        import cv2
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    if img.ndim != 2 or min(img.shape) < 16:
        raise MatchingError(f"expected an image [H, W] or [H, W, 3] of at least 16 px, "
                            f"got {img.shape}")
    if img.dtype != np.uint8:
        # float images in [0, 1] and 16-bit images are both common; rescale them to 8 bits
        unit = img.dtype.kind == "f" and img.max() <= 1.0
        scale = 255.0 if unit else 255.0 / max(float(img.max()), 1.0)
        img = np.clip(img.astype(np.float32) * scale, 0, 255).astype(np.uint8)
    return img


@dataclass
class Described:
    """One frame as a matcher described it. features: the matcher's own (keypoints and
    descriptors, backbone maps), in pixels of the working image; scale: ``(sx, sy)`` = working
    size / original size (``(1, 1)`` when the frame was described at its own size)."""

    features: Any
    scale: tuple[float, float]


def ratio_test(D: np.ndarray, ratio: float, mutual: bool, allowed: np.ndarray | None = None,
               distance=np.sqrt, floor: float = 1e-12):
    """Lowe's ratio test on a descriptor distance matrix ``D [N0, N1]`` (``distance(D)`` is the
    distance the ratio is of: ``np.sqrt`` of squared L2), optionally mutual and among the
    ``allowed`` pairs only: indices ``[M]``, ``[M]`` and conf ``1 - d1 / d2`` ``[M]``. A keypoint
    with fewer than two candidates has no ratio to pass; ``floor`` bounds the second distance."""
    import torch

    if allowed is not None:
        D = np.where(allowed, D, np.inf)
    # the two nearest of each row, in order: torch's top-k selects them 2-3x faster than numpy's
    # argpartition and argsort. Where the nearest two tie the ratio is 1 and fails, whichever comes
    # first, unless both are at distance 0 (two identical descriptors): then either is the match
    dd, two = torch.topk(torch.from_numpy(np.ascontiguousarray(D)), 2, dim=1, largest=False, sorted=True)
    two, dd = two.numpy(), distance(dd.numpy())
    with np.errstate(invalid="ignore"):  # inf / inf: a keypoint without two candidates
        r = dd[:, 0] / np.maximum(dd[:, 1], floor)
    keep = (r < ratio) & np.isfinite(dd[:, 1])
    if mutual:
        keep &= D.argmin(axis=0)[two[:, 0]] == np.arange(len(D))
    i0 = np.flatnonzero(keep)
    return i0, two[i0, 0], (1.0 - r[i0]).astype(np.float32)


def working_size(height: int, width: int, max_side: int) -> tuple[int, int]:
    """``(H', W')`` with the longer side at most ``max_side`` px (0: no limit), aspect kept."""
    if max_side <= 0 or max(height, width) <= max_side:
        return height, width
    s = max_side / max(height, width)
    return max(16, round(height * s)), max(16, round(width * s))


def to_original(kpts: np.ndarray, scale: tuple[float, float]) -> np.ndarray:
    """Working-image pixels ``[N, 2]`` -> original-image pixels. OpenCV puts pixel centres at
    integers, so the image edges (at -0.5) scale with the image: ``u = (u' + 0.5) / sx - 0.5``."""
    if scale == (1.0, 1.0):
        return kpts
    return (kpts + 0.5) / np.array(scale, dtype=np.float32) - 0.5


class Matcher:
    """Base of every matcher: per-frame features in an LRU of ``cache_frames`` entries, each
    frame described at :meth:`working_shape` (its longer side at most ``max_side`` px; 0: as is).

    Subclasses implement ``_extract(gray [H', W'] uint8) -> features`` and
    ``_match_features(f0, f1) -> Matches`` in pixels of the working images; the base maps them
    back to the original images.
    """

    name = "base"

    def __init__(self, *, max_matches: int, cache_frames: int, max_side: int):
        self.max_matches = int(max_matches)
        self.cache_frames = max(0, int(cache_frames))
        self.max_side = int(max_side)
        self._cache: OrderedDict[Hashable, Described] = OrderedDict()
        self._extracting = threading.Lock()  # one extraction at a time: backends share state

    def working_shape(self, height: int, width: int) -> tuple[int, int]:
        """``(H', W')`` a frame of ``height x width`` px is described at."""
        return working_size(height, width, self.max_side)

    def describe(self, img: np.ndarray) -> Described:
        """The features of one image at the working size; touches no state (the odometry
        describes the next frame on a second thread while it solves the current one)."""
        gray = to_gray(img)
        h, w = gray.shape
        h2, w2 = self.working_shape(h, w)
        if (h2, w2) != (h, w):
            import cv2
            interpolation = cv2.INTER_AREA if h2 < h else cv2.INTER_LINEAR  # area: no aliasing
            gray = cv2.resize(gray, (w2, h2), interpolation=interpolation)
        with self._extracting:
            features = self._extract(gray)
        return Described(features, (w2 / w, h2 / h))

    def detect(self, frame_id: Hashable | None, img: np.ndarray) -> Described:
        """Features of one frame, computed once per ``frame_id`` (``None``: never cached)."""
        if frame_id is not None and frame_id in self._cache:
            self._cache.move_to_end(frame_id)
            return self._cache[frame_id]
        described = self.describe(img)
        self.remember(frame_id, described)
        return described

    def remember(self, frame_id: Hashable | None, described: Described) -> None:
        """Cache features described elsewhere (:meth:`describe`) under ``frame_id``."""
        if frame_id is None or self.cache_frames <= 0:
            return
        self._cache[frame_id] = described
        self._cache.move_to_end(frame_id)
        while len(self._cache) > self.cache_frames:
            self._cache.popitem(last=False)

    def match_frames(self, id0: Hashable, img0: np.ndarray, id1: Hashable,
                     img1: np.ndarray) -> Matches:
        """Match two frames of a sequence; each frame's features are reused across pairs."""
        d0, d1 = self.detect(id0, img0), self.detect(id1, img1)
        m = self._match_features(d0.features, d1.features).top(self.max_matches)
        return Matches(to_original(m.kpts0, d0.scale), to_original(m.kpts1, d1.scale), m.conf)

    def match_frames_guided(self, id0: Hashable, img0: np.ndarray, id1: Hashable, img1: np.ndarray,
                            F: np.ndarray, band_px: float) -> Matches | None:
        """Match two frames among the candidates near the epipolar lines of a predicted motion
        (``F``: fundamental matrix, ``x1^T F x0 = 0`` in original pixels): each keypoint of frame 0
        takes its nearest descriptor among frame 1's keypoints within ``band_px`` px of its line
        in the working image, by the matcher's own test among those only. At a wide baseline the
        nearest descriptor over the whole image is often a look-alike, so the plain ratio test
        refuses the true match; within the band there are few look-alikes. None where the matcher
        does not implement ``_match_allowed``: LoFTR (dense, no descriptors to search so) and
        XFeat (not done)."""
        if type(self)._match_allowed is Matcher._match_allowed:
            return None
        d0, d1 = self.detect(id0, img0), self.detect(id1, img1)
        f0, f1 = d0.features, d1.features
        if f0.desc is None or f1.desc is None or len(f0.kpts) < 2 or len(f1.kpts) < 2:
            return Matches(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))
        p0, p1 = to_original(f0.kpts, d0.scale), to_original(f1.kpts, d1.scale)
        lines = np.column_stack([p0, np.ones(len(p0))]) @ np.asarray(F, dtype=float).T  # in image 1
        norm = np.maximum(np.linalg.norm(lines[:, :2], axis=1), 1e-12)
        distance = np.abs(lines @ np.column_stack([p1, np.ones(len(p1))]).T) / norm[:, None]  # px
        allowed = distance * float(np.mean(d1.scale)) < band_px  # in the working image's pixels
        i0, i1, conf = self._match_allowed(f0, f1, allowed)
        m = Matches(f0.kpts[i0], f1.kpts[i1], conf).top(self.max_matches)
        return Matches(to_original(m.kpts0, d0.scale), to_original(m.kpts1, d1.scale), m.conf)

    def match(self, img0: np.ndarray, img1: np.ndarray) -> Matches:
        """Match two images without touching the cache."""
        return self.match_frames(None, img0, None, img1)

    def clear(self) -> None:
        self._cache.clear()

    def _extract(self, gray: np.ndarray) -> Any:
        raise NotImplementedError

    def _match_features(self, f0: Any, f1: Any) -> Matches:
        raise NotImplementedError

    def _match_allowed(self, f0: Any, f1: Any, allowed: np.ndarray):
        """Indices ``[M]``, ``[M]`` and conf ``[M]`` of the matches among the candidate pairs
        ``allowed [N0, N1]`` of two frames' keypoints (``kpts``, ``desc``); matchers with keypoint
        descriptors implement it, for :meth:`match_frames_guided`."""
        raise NotImplementedError
