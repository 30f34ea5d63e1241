"""ORB keypoints spread over the image as ORB-SLAM spreads them, matched by Hamming distance.

ORB-SLAM (Mur-Artal et al. 2015) detects FAST corners on an 8-level pyramid (scale 1.2) and keeps
an even share of them in every region of the image, so a textured patch cannot take all the
keypoints and the epipolar geometry is constrained across the whole view. Here OpenCV's ORB
detects :data:`OVERDETECT` times the wanted count with a low FAST threshold, a grid of
:data:`GRID_CELL_PX` cells keeps the strongest corners of each cell up to an equal quota, and only
those are described (rBRIEF, 256 bits). Pairs are matched by exact brute-force Hamming distance
with Lowe's ratio test and a mutual check.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epigraph_vo.matching.base import Matcher, Matches, ratio_test

OVERDETECT = 3  # corners detected per kept one, so every cell has candidates to choose from
FAST_THRESHOLD = 7  # ORB-SLAM's lower FAST threshold (it retries cells at 7 after 20)
GRID_CELL_PX = 30  # ORB-SLAM's cell size
DESCRIPTOR_BITS = 256


@dataclass
class OrbFeatures:
    """kpts: ``[N, 2]`` float32 pixels ``(u, v)``; desc: ``[N, 32]`` uint8 (None when N = 0)."""

    kpts: np.ndarray
    desc: np.ndarray | None


def spread(points: np.ndarray, response: np.ndarray, shape: tuple[int, int], n: int,
           cell_px: float = GRID_CELL_PX) -> np.ndarray:
    """Indices of at most ``n`` of ``points [N, 2]`` (pixels), spread over a grid of ``cell_px``
    cells of an image of ``shape`` ``(H, W)``: each cell keeps its strongest ``response`` up to a
    quota, which grows until ``n`` are kept or the cells run dry (the strongest first overall)."""
    if len(points) <= n:
        return np.arange(len(points))
    h, w = shape
    cols = max(1, int(np.ceil(w / cell_px)))
    cell = (np.clip(points[:, 1] // cell_px, 0, np.ceil(h / cell_px) - 1) * cols
            + np.clip(points[:, 0] // cell_px, 0, cols - 1)).astype(np.int64)
    order = np.lexsort((-response, cell))  # by cell, strongest first within a cell
    sorted_cells = cell[order]
    starts = np.searchsorted(sorted_cells, sorted_cells, side="left")
    rank = np.empty(len(points), dtype=np.int64)
    rank[order] = np.arange(len(points)) - starts  # 0 = strongest of its cell
    # take whole ranks (every cell's best, then every cell's second...), strongest first within one
    pick = np.lexsort((-response, rank))[:n]
    return np.sort(pick)


class OrbMatcher(Matcher):
    """ORB corners (OpenCV) spread by a grid, Hamming nearest neighbours with the ratio test.

    conf = ``1 - d1 / d2`` (best over second-best Hamming distance), in ``[0, 1]``.
    """

    name = "orb"

    @classmethod
    def from_config(cls, cfg):
        """The matcher of a :class:`~epigraph_vo.config.MatcherConfig` (its ``orb_*`` keys)."""
        return cls(n_features=cfg.orb_features, ratio=cfg.orb_ratio, max_matches=cfg.max_matches,
                   cache_frames=cfg.cache_frames, max_side=cfg.max_side)

    def __init__(self, *, n_features: int, ratio: float, max_matches: int, cache_frames: int,
                 max_side: int):
        import cv2
        super().__init__(max_matches=max_matches, cache_frames=cache_frames, max_side=max_side)
        self.n_features = int(n_features)
        self.ratio = float(ratio)
        self._orb = cv2.ORB_create(nfeatures=OVERDETECT * self.n_features, scaleFactor=1.2,
                                   nlevels=8, fastThreshold=FAST_THRESHOLD)
        self._bf = cv2.BFMatcher(cv2.NORM_HAMMING)

    def _extract(self, gray: np.ndarray) -> OrbFeatures:
        corners = self._orb.detect(gray, None)
        if corners:
            pts = np.array([k.pt for k in corners], dtype=np.float32)
            strength = np.array([k.response for k in corners], dtype=np.float32)
            corners = [corners[i] for i in spread(pts, strength, gray.shape, self.n_features)]
        corners, desc = self._orb.compute(gray, corners)
        kpts = np.array([k.pt for k in corners], dtype=np.float32).reshape(-1, 2)
        return OrbFeatures(kpts, desc)

    def _match_allowed(self, f0: OrbFeatures, f1: OrbFeatures, allowed: np.ndarray):
        """The ratio test and the mutual check on the exact Hamming distances, ``allowed`` pairs only."""
        bits0, bits1 = (np.unpackbits(d, axis=1).astype(np.float32) for d in (f0.desc, f1.desc))
        D = bits0.sum(1)[:, None] + bits1.sum(1)[None, :] - 2.0 * (bits0 @ bits1.T)  # Hamming
        return ratio_test(D, self.ratio, True, allowed, lambda d: d, 1.0)

    def _match_features(self, f0: OrbFeatures, f1: OrbFeatures) -> Matches:
        empty = Matches(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))
        if f0.desc is None or f1.desc is None or len(f0.kpts) < 2 or len(f1.kpts) < 2:
            return empty
        pairs = [p for p in self._bf.knnMatch(f0.desc, f1.desc, k=2) if len(p) == 2]
        if not pairs:
            return empty
        i0 = np.array([p[0].queryIdx for p in pairs])
        i1 = np.array([p[0].trainIdx for p in pairs])
        dist = np.array([[p[0].distance, p[1].distance] for p in pairs], dtype=np.float32)
        ratio = dist[:, 0] / np.maximum(dist[:, 1], 1.0)
        back = np.full(len(f1.kpts), -1)
        for m in self._bf.match(f1.desc, f0.desc):
            back[m.queryIdx] = m.trainIdx
        keep = (ratio < self.ratio) & (back[i1] == i0)
        return Matches(f0.kpts[i0[keep]], f1.kpts[i1[keep]], (1.0 - ratio[keep]).astype(np.float32))
