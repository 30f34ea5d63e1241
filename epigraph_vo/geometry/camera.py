"""Pinhole intrinsics and normalization with ``K^-1``."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PinholeCamera:
    """``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` in pixels (OpenCV pixel-centre convention)."""

    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_K(cls, K: np.ndarray) -> "PinholeCamera":
        K = np.asarray(K, dtype=float).reshape(3, 3)
        return cls(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def K_inv(self) -> np.ndarray:
        return np.array([[1.0 / self.fx, 0.0, -self.cx / self.fx],
                         [0.0, 1.0 / self.fy, -self.cy / self.fy],
                         [0.0, 0.0, 1.0]])

    def normalize(self, px: np.ndarray) -> np.ndarray:
        """Pixels ``[N, 2]`` -> normalized homogeneous points ``K^-1 [u, v, 1]^T`` as ``[N, 3]``."""
        return normalize_points(px, self.K)

    def project(self, X_cam: np.ndarray) -> np.ndarray:
        """Points in the camera frame ``[N, 3]`` (z forward) -> pixels ``[N, 2]``."""
        X = np.asarray(X_cam, dtype=float)
        z = X[:, 2:3]
        return np.column_stack([self.fx * X[:, 0:1] / z + self.cx, self.fy * X[:, 1:2] / z + self.cy])


def mean_focal(K0: np.ndarray, K1: np.ndarray) -> float:
    """The mean of both cameras' ``fx`` and ``fy``: the pixels per normalized unit of a pair."""
    return float(K0[0, 0] + K0[1, 1] + K1[0, 0] + K1[1, 1]) / 4.0


def normalize_points(px: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pixels ``[N, 2]`` -> ``K^-1 [u, v, 1]^T`` as ``[N, 3]`` (third coordinate 1)."""
    px = np.asarray(px, dtype=float).reshape(-1, 2)
    K = np.asarray(K, dtype=float)
    x = (px[:, 0] - K[0, 2] - K[0, 1] * (px[:, 1] - K[1, 2]) / K[1, 1]) / K[0, 0]
    y = (px[:, 1] - K[1, 2]) / K[1, 1]
    return np.column_stack([x, y, np.ones(len(px))])
