"""The keyframe buffer and the keyframe-selection policy."""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass
class Keyframe:
    """A frame that later frames are matched against. T_odom_cam: ``[4, 4]``; image: ``[H, W]`` uint8."""

    frame_id: int
    stamp: float
    image: np.ndarray
    K: np.ndarray
    T_odom_cam: np.ndarray
    covariance: np.ndarray
    n_inliers: int = 0  # inliers of the estimate that made it a keyframe (0 for the first)
    # the inliers of that estimate, triangulated: (keypoints [M, 2] px in this image, their depths
    # [M] in metres in this camera), for the next pair's relative scale; None for the first
    landmarks: tuple[np.ndarray, np.ndarray] | None = None


class KeyframeBuffer:
    """The last ``size`` keyframes, newest last."""

    def __init__(self, size: int):
        self._frames: deque[Keyframe] = deque(maxlen=max(1, int(size)))

    def add(self, kf: Keyframe) -> None:
        self._frames.append(kf)

    @property
    def newest(self) -> Keyframe | None:
        return self._frames[-1] if self._frames else None

    def clear(self) -> None:
        self._frames.clear()

    def __len__(self) -> int:
        return len(self._frames)

    def __iter__(self):
        return iter(self._frames)


class KeyframePolicy:
    """A frame becomes a keyframe on enough parallax, on too few inliers, or after a gap.

    Parallax is the median pixel flow of the inlier matches; the inlier test compares with the
    inliers the current keyframe had when it was made, so the keyframe is renewed before
    tracking against it degrades.
    """

    def __init__(self, min_parallax_px: float, min_inlier_ratio: float, max_gap: int):
        self.min_parallax_px = float(min_parallax_px)
        self.min_inlier_ratio = float(min_inlier_ratio)
        self.max_gap = int(max_gap)

    def is_keyframe(self, parallax_px: float, n_inliers: int, kf_inliers: int, gap: int) -> bool:
        if gap >= self.max_gap or parallax_px >= self.min_parallax_px:
            return True
        return kf_inliers > 0 and n_inliers < self.min_inlier_ratio * kf_inliers
