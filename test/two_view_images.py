"""A synthetic image pair with a known relative pose, for matcher and `pose` tests.

Camera 1 sees two textured planes (a frontal wall on the left half, a slanted one on the right),
so the essential matrix is unique (one plane alone is a degenerate scene for E). Image 2 is
image 1 warped by each plane's homography ``H = K (R + t n^T / d) K^-1`` for ``X_2 = R X_1 + t``.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from epigraph_vo.geometry import invert, make_pose, so3_exp

SIZE = (320, 240)  # width, height px
K = np.array([[300.0, 0.0, 160.0], [0.0, 300.0, 120.0], [0.0, 0.0, 1.0]])
PLANES = ((np.array([0.0, 0.0, 1.0]), 8.0),  # (normal n, distance d): n . X_1 = d, left half
          (np.array([-0.4, 0.0, 1.0]) / np.hypot(0.4, 1.0), 5.0))  # slanted, right half


@dataclass
class ViewPair:
    img0: np.ndarray  # [H, W] uint8
    img1: np.ndarray
    K: np.ndarray
    T_rel: np.ndarray  # [4, 4] pose of camera 2 in camera 1


def noise_texture(rng: np.random.Generator, size=SIZE) -> np.ndarray:
    """Multi-scale random noise: blobs from 3 to 24 px, contrast-stretched to uint8."""
    w, h = size
    img = np.zeros((h, w), np.float32)
    for cell in (3, 6, 12, 24):
        small = rng.random((h // cell + 2, w // cell + 2)).astype(np.float32)
        img += cv2.resize(small, (w + 2 * cell, h + 2 * cell), interpolation=cv2.INTER_CUBIC)[:h, :w]
    img = (img - img.min()) / (img.max() - img.min())
    return (255 * img).astype(np.uint8)


def plane_homography(T_rel: np.ndarray, n: np.ndarray, d: float, K: np.ndarray = K) -> np.ndarray:
    """Pixels of camera 1 -> camera 2 for points on the plane ``n . X_1 = d``."""
    T21 = invert(T_rel)
    H = K @ (T21[:3, :3] + np.outer(T21[:3, 3], n) / d) @ np.linalg.inv(K)
    return H / H[2, 2]


def make_pair(seed: int = 0, angle_deg: float = 3.0, t=(0.25, 0.05, 0.6)) -> ViewPair:
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    T_rel = make_pose(so3_exp(np.radians(angle_deg) * axis / np.linalg.norm(axis)), t)
    img0 = noise_texture(rng)
    w, h = SIZE
    left = np.zeros((h, w), np.uint8)
    left[:, : w // 2] = 255
    out = np.zeros((h, w), np.float32)
    for (n, d), mask in zip(PLANES, (left, 255 - left)):
        H = plane_homography(T_rel, n, d)
        warped = cv2.warpPerspective(img0, H, (w, h), flags=cv2.INTER_LINEAR)
        seen = cv2.warpPerspective(mask, H, (w, h), flags=cv2.INTER_NEAREST) > 127
        out[seen] = warped[seen]
    return ViewPair(img0, out.astype(np.uint8), K.copy(), T_rel)
