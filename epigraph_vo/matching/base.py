"""The matcher interface: ``match(img0, img1) -> Matches``."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
