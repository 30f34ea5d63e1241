"""The matcher interface: ``match(img0, img1) -> Matches``, with features cached per frame.

A :class:`Matcher` splits matching into a per-frame step (``_extract``: keypoints and descriptors,
or LoFTR's backbone maps) and a per-pair step (``_match_features``). ``match_frames`` keys the
per-frame step by a frame id in a small LRU, so a video frame is described once, not once per pair.
"""
from __future__ import annotations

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


class Matcher:
    """Base of every matcher: per-frame features in an LRU of ``cache_frames`` entries.

    Subclasses implement ``_extract(gray [H, W] uint8) -> features`` and
    ``_match_features(f0, f1) -> Matches`` (pixels of the original images).
    """

    name = "base"

    def __init__(self, max_matches: int = 6000, cache_frames: int = 4):
        self.max_matches = int(max_matches)
        self.cache_frames = max(0, int(cache_frames))
        self._cache: OrderedDict[Hashable, Any] = OrderedDict()

    def detect(self, frame_id: Hashable | None, img: np.ndarray) -> Any:
        """Features of one frame, computed once per ``frame_id`` (``None``: never cached)."""
        if frame_id is not None and frame_id in self._cache:
            self._cache.move_to_end(frame_id)
            return self._cache[frame_id]
        features = self._extract(to_gray(img))
        if frame_id is not None and self.cache_frames > 0:
            self._cache[frame_id] = features
            while len(self._cache) > self.cache_frames:
                self._cache.popitem(last=False)
        return features

    def match_frames(self, id0: Hashable, img0: np.ndarray, id1: Hashable,
                     img1: np.ndarray) -> Matches:
        """Match two frames of a sequence; each frame's features are reused across pairs."""
        matches = self._match_features(self.detect(id0, img0), self.detect(id1, img1))
        return matches.top(self.max_matches)

    def match(self, img0: np.ndarray, img1: np.ndarray) -> Matches:
        """Match two images without touching the cache."""
        return self.match_frames(None, img0, None, img1)

    def clear(self) -> None:
        self._cache.clear()

    def _extract(self, gray: np.ndarray) -> Any:
        raise NotImplementedError

    def _match_features(self, f0: Any, f1: Any) -> Matches:
        raise NotImplementedError
