"""A synthetic street for testing and profiling BA: a car-like camera between two facades.

The world frame is the first camera's (x right, y down, z forward); the camera drives along +z at
``spacing_m`` per keyframe with a slow yaw, 1.65 m above the road, like KITTI's. Scene points lie
on the two facades and on the road. Each point has one noisy pixel per keyframe (a detector's
keypoint), so matches of the same point in several pairs chain into one track.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epigraph_vo.geometry.rotation import so3_exp
from epigraph_vo.geometry.se3 import invert, make_pose

KITTI_K = np.array([[718.856, 0.0, 607.1928], [0.0, 718.856, 185.2157], [0.0, 0.0, 1.0]])
KITTI_SIZE = (1241, 376)


@dataclass
class StreetScene:
    """poses: ``[F, 4, 4]`` true ``T_w_c``; points: ``[P, 3]`` world, m; pixels: ``[F, P, 2]``
    noisy ``(u, v)`` px, NaN where the point is out of view; K ``[3, 3]``; size ``(w, h)`` px."""

    poses: np.ndarray
    points: np.ndarray
    pixels: np.ndarray
    K: np.ndarray
    size: tuple[int, int]

    def visible(self, i: int) -> np.ndarray:
        """``[P]`` bool: points seen in keyframe ``i``."""
        return np.isfinite(self.pixels[i, :, 0])

    def matches(self, i: int, j: int, outlier_ratio: float = 0.0, recall: float = 1.0,
                rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Pixels ``([N, 2], [N, 2])`` of the points seen in both keyframes.

        recall: share of those a matcher finds (drawn per pair, so tracks break as in real
        matching); outlier_ratio: share of the image-j ends moved to random pixels (wrong matches).
        """
        rng = rng or np.random.default_rng(0)
        both = np.nonzero(self.visible(i) & self.visible(j))[0]
        both = both[rng.random(len(both)) < recall]
        kpts_i, kpts_j = self.pixels[i, both].copy(), self.pixels[j, both].copy()
        if outlier_ratio > 0:
            bad = rng.random(len(both)) < outlier_ratio
            kpts_j[bad] = rng.uniform([0, 0], self.size, size=(int(bad.sum()), 2))
        return kpts_i, kpts_j

    def relative(self, i: int, j: int) -> np.ndarray:
        """True ``T_rel = inv(T_w_i) @ T_w_j``."""
        return invert(self.poses[i]) @ self.poses[j]


def street_scene(n_keyframes: int = 10, spacing_m: float = 1.0, n_points: int = 1000,
                 noise_px: float = 1.0, yaw_deg: float = 0.5, seed: int = 0,
                 K: np.ndarray = KITTI_K, size: tuple[int, int] = KITTI_SIZE) -> StreetScene:
    """A street of ``n_keyframes`` keyframes and about ``n_points`` points in view of the path.

    yaw_deg: turn per keyframe (about the camera's y axis); noise_px: Gaussian pixel noise sigma.
    """
    rng = np.random.default_rng(seed)
    poses = _drive(n_keyframes, spacing_m, yaw_deg)
    points = _street_points(rng, n_points, poses)
    pixels = np.stack([_observe(points, T, K, size) for T in poses])
    pixels += rng.normal(0.0, noise_px, pixels.shape)
    return StreetScene(poses, points, pixels, np.asarray(K, dtype=float), tuple(size))


def perturb_poses(poses: np.ndarray, rot_deg: float, trans_m: float,
                  rng: np.random.Generator, keep_first: bool = True) -> np.ndarray:
    """``[F, 4, 4]`` poses with random rotation (deg, per axis sigma) and translation (m) noise."""
    out = np.array(poses, dtype=float)
    for f in range(1 if keep_first else 0, len(out)):
        dR = so3_exp(np.radians(rng.normal(0.0, rot_deg, 3)))
        out[f] = out[f] @ make_pose(dR, rng.normal(0.0, trans_m, 3))
    return out


def _drive(n: int, spacing_m: float, yaw_deg: float) -> np.ndarray:
    """Camera poses along +z turning slowly about y (the camera's vertical, y down)."""
    poses, T = [], np.eye(4)
    step = make_pose(so3_exp([0.0, np.radians(yaw_deg), 0.0]), [0.0, 0.0, spacing_m])
    for _ in range(n):
        poses.append(T.copy())
        T = T @ step
    return np.stack(poses)


def _street_points(rng: np.random.Generator, n: int, poses: np.ndarray) -> np.ndarray:
    """Facade points (x = +-6..10 m, 0.5-6 m up) and road points (y = +1.65 m) near the path."""
    along = rng.uniform(3.0, 40.0 + np.linalg.norm(poses[-1][:3, 3]), n)
    side = rng.choice([-1.0, 1.0], n) * rng.uniform(6.0, 10.0, n)
    height = -rng.uniform(-1.0, 6.0, n)
    road = rng.random(n) < 0.3
    side[road] = rng.uniform(-5.0, 5.0, int(road.sum()))
    height[road] = 1.65
    # place the street along the path's own heading so that a turning path keeps its facades
    origins = np.stack([_nearest_frame(poses, a) for a in along])
    local = np.column_stack([side, height, along - origins[:, 1]])
    idx = origins[:, 0].astype(int)
    return np.einsum("nij,nj->ni", poses[idx, :3, :3], local) + poses[idx, :3, 3]


def _nearest_frame(poses: np.ndarray, along: float) -> np.ndarray:
    """(index, arc length) of the last pose before ``along`` metres of travel."""
    steps = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    i = int(np.clip(np.searchsorted(arc, along) - 1, 0, len(poses) - 1))
    return np.array([i, arc[i]])


def _observe(points: np.ndarray, T_w_c: np.ndarray, K: np.ndarray,
             size: tuple[int, int]) -> np.ndarray:
    """``[P, 2]`` exact pixels of points 1-60 m ahead and inside the image, NaN elsewhere."""
    T = invert(T_w_c)
    Xc = points @ T[:3, :3].T + T[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (Xc[:, :2] / Xc[:, 2:3]) @ K[:2, :2].T + K[:2, 2]
    inside = ((Xc[:, 2] > 1.0) & (Xc[:, 2] < 60.0) & (uv[:, 0] >= 0) & (uv[:, 1] >= 0)
              & (uv[:, 0] <= size[0] - 1) & (uv[:, 1] <= size[1] - 1))
    uv[~inside] = np.nan
    return uv


def noisy_relative(T_rel: np.ndarray, rot_deg: float, trans_rel: float,
                   rng: np.random.Generator) -> np.ndarray:
    """A relative pose as an odometry front end measures it: rotation noise (deg, per axis
    sigma) and translation noise as a fraction of the step length (direction and scale)."""
    step = np.linalg.norm(T_rel[:3, 3])
    noise = make_pose(so3_exp(np.radians(rng.normal(0.0, rot_deg, 3))),
                      rng.normal(0.0, trans_rel * step, 3))
    return T_rel @ noise
