"""SIFT keypoints (OpenCV) matched by Lowe's ratio test, optionally mutual: the offline default."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epigraph_vo.matching.base import Matcher, Matches, MatchingError, ratio_test


@dataclass
class SiftFeatures:
    """kpts: ``[N, 2]`` float32 pixels ``(u, v)``; desc: ``[N, 128]`` float32 (None when N = 0)."""

    kpts: np.ndarray
    desc: np.ndarray | None


SEARCHES = ("bf", "flann")  # bf: exact, by matrix product; flann: OpenCV's approximate kd-trees


def _sift_and_search(n_features: int, search: str):
    """``cv2.SIFT`` and the descriptor search: exact brute force (one BLAS matrix product, None
    here), or FLANN's randomized kd-trees (approximate: 98-99 % of its matches are the exact ones;
    it costs less only when frames have thousands of keypoints, see docs/BENCHMARKS.md)."""
    import cv2
    if search not in SEARCHES:
        raise MatchingError(f"unknown matcher.sift_search '{search}' "
                            f"(known: {', '.join(SEARCHES)})")
    matcher = None
    if search == "flann":
        matcher = cv2.FlannBasedMatcher({"algorithm": 1, "trees": 4}, {"checks": 64})  # 1 = KD-tree
    return cv2.SIFT_create(nfeatures=n_features), matcher


def squared_distances(d0: np.ndarray, d1: np.ndarray) -> np.ndarray:
    """``[N0, N1]`` squared L2 distances as one matrix product (torch's, which beats numpy's
    OpenBLAS here): exact, and several times faster than OpenCV's brute-force matcher."""
    import torch

    a = torch.from_numpy(np.ascontiguousarray(d0, dtype=np.float32))
    b = torch.from_numpy(np.ascontiguousarray(d1, dtype=np.float32))
    D = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * (a @ b.T)
    return D.clamp_min_(0.0).numpy()


class SiftMatcher(Matcher):
    """``cv2.SIFT`` detected once per frame, L2 nearest neighbours with the ratio test.

    conf = ``1 - d1 / d2`` (best over second-best descriptor distance), in ``[0, 1]``.
    """

    name = "sift"

    @classmethod
    def from_config(cls, cfg):
        """The matcher of a :class:`~epigraph_vo.config.MatcherConfig` (its ``sift_*`` keys)."""
        return cls(n_features=cfg.sift_features, ratio=cfg.sift_ratio, mutual=cfg.sift_mutual,
                   max_matches=cfg.max_matches, cache_frames=cfg.cache_frames, search=cfg.sift_search,
                   max_side=cfg.max_side)

    def __init__(self, *, n_features: int, ratio: float, mutual: bool, max_matches: int,
                 cache_frames: int, search: str, max_side: int):
        super().__init__(max_matches=max_matches, cache_frames=cache_frames, max_side=max_side)
        self.ratio = float(ratio)
        self.mutual = bool(mutual)
        self._sift, self._bf = _sift_and_search(int(n_features), search)

    def _extract(self, gray: np.ndarray) -> SiftFeatures:
        keypoints, desc = self._sift.detectAndCompute(gray, None)
        kpts = np.array([k.pt for k in keypoints], dtype=np.float32).reshape(-1, 2)
        return SiftFeatures(kpts, desc)

    def _match_features(self, f0: SiftFeatures, f1: SiftFeatures) -> Matches:
        if f0.desc is None or f1.desc is None or len(f0.kpts) < 2 or len(f1.kpts) < 2:
            return Matches(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))
        if self._bf is None:
            i0, i1, conf = self._exact_matches(f0.desc, f1.desc)
        else:
            i0, i1, conf = self._ratio_matches(f0.desc, f1.desc)
            if self.mutual:
                back = self._nearest(f1.desc, f0.desc)
                keep = back[i1] == i0
                i0, i1, conf = i0[keep], i1[keep], conf[keep]
        return Matches(f0.kpts[i0], f1.kpts[i1], conf)

    def _match_allowed(self, f0: SiftFeatures, f1: SiftFeatures, allowed: np.ndarray):
        return self._exact_matches(f0.desc, f1.desc, allowed)

    def _exact_matches(self, d0: np.ndarray, d1: np.ndarray, allowed: np.ndarray | None = None):
        """Ratio test (and mutual check) on the exact distance matrix; ``allowed [N0, N1]``: only
        these candidate pairs are compared."""
        return ratio_test(squared_distances(d0, d1), self.ratio, self.mutual, allowed, np.sqrt, 1e-12)

    def _ratio_matches(self, d0: np.ndarray, d1: np.ndarray):
        """FLANN: indices ``[M]``, ``[M]`` and conf ``[M]`` of the matches that pass the ratio test."""
        pairs = [p for p in self._bf.knnMatch(d0, d1, k=2) if len(p) == 2]
        if not pairs:
            return np.zeros(0, int), np.zeros(0, int), np.zeros(0, np.float32)
        i0 = np.array([p[0].queryIdx for p in pairs])
        i1 = np.array([p[0].trainIdx for p in pairs])
        dist = np.array([[p[0].distance, p[1].distance] for p in pairs], dtype=np.float32)
        ratio = dist[:, 0] / np.maximum(dist[:, 1], 1e-12)
        keep = ratio < self.ratio
        return i0[keep], i1[keep], (1.0 - ratio[keep]).astype(np.float32)

    def _nearest(self, d_from: np.ndarray, d_to: np.ndarray) -> np.ndarray:
        """For each descriptor of ``d_from``, the index of its nearest neighbour in ``d_to``."""
        out = np.full(len(d_from), -1)
        for m in self._bf.match(d_from, d_to):
            out[m.queryIdx] = m.trainIdx
        return out
