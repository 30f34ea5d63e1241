"""Landmarks from tracks: ray midpoints from the two most distant views, with cheirality and
parallax checks.

Poses are ``T_w_c`` (camera-to-world, camera z forward); points are in the world frame, metres.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epigraph_vo.ba.tracks import Tracks
from epigraph_vo.geometry.se3 import invert


@dataclass
class Landmarks:
    """points: ``[n_tracks, 3]`` world, m; parallax_deg: ``[n_tracks]`` angle between the rays of
    the two views used; valid: ``[n_tracks]`` bool, finite and in front of every observing camera
    (parallel rays give NaN points, so no parallax is invalid too)."""

    points: np.ndarray
    parallax_deg: np.ndarray
    valid: np.ndarray


def triangulate_tracks(tracks: Tracks, T_w_c: np.ndarray, K: np.ndarray) -> Landmarks:
    """Triangulate every track from its two views with the widest baseline.

    T_w_c: ``[V, 4, 4]`` poses of the window's keyframes; K: ``[V, 3, 3]`` intrinsics.
    """
    if tracks.n_tracks == 0:
        return Landmarks(np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=bool))
    rows = tracks.observation_matrix(len(T_w_c))
    a, b = _widest_views(rows, T_w_c[:, :3, 3])
    idx = np.arange(tracks.n_tracks)
    T_c_w = invert(T_w_c)
    rays = world_rays(tracks, T_w_c, K)
    d_a, d_b = rays[rows[idx, a]], rays[rows[idx, b]]
    X = _midpoint(T_w_c[a, :3, 3], T_w_c[b, :3, 3], d_a, d_b)
    parallax = ray_angle_deg(d_a, d_b)
    depth = observation_depths(X, tracks, T_c_w)
    in_front = np.bincount(tracks.track, weights=(depth <= 0), minlength=tracks.n_tracks) == 0
    valid = np.isfinite(X).all(axis=1) & in_front
    return Landmarks(X, parallax, valid)


def world_rays(tracks: Tracks, T_w_c: np.ndarray, K: np.ndarray) -> np.ndarray:
    """``[M, 3]`` viewing directions ``R_w_c K^-1 [u, v, 1]`` of the observations (world frame)."""
    Kv = K[tracks.view]
    y = (tracks.pixels[:, 1] - Kv[:, 1, 2]) / Kv[:, 1, 1]
    x = (tracks.pixels[:, 0] - Kv[:, 0, 2] - Kv[:, 0, 1] * y) / Kv[:, 0, 0]
    rays = np.column_stack([x, y, np.ones(len(x))])
    return np.einsum("mij,mj->mi", T_w_c[tracks.view, :3, :3], rays)


def observation_depths(X: np.ndarray, tracks: Tracks, T_c_w: np.ndarray) -> np.ndarray:
    """``[M]`` depth (camera z, m) of each observation's landmark in its keyframe."""
    R = T_c_w[tracks.view, 2, :3]
    return np.einsum("mi,mi->m", R, X[tracks.track]) + T_c_w[tracks.view, 2, 3]


def reprojection_errors(X: np.ndarray, tracks: Tracks, T_w_c: np.ndarray,
                        K: np.ndarray) -> np.ndarray:
    """``[M]`` pixel distance between each observation and its landmark's projection.

    X: ``[n_tracks, 3]`` world points; behind-camera observations get ``inf``.
    """
    T_c_w = invert(T_w_c)[tracks.view]
    Xc = np.einsum("mij,mj->mi", T_c_w[:, :3, :3], X[tracks.track]) + T_c_w[:, :3, 3]
    Kv = K[tracks.view]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = Kv[:, 0, 0] * Xc[:, 0] / Xc[:, 2] + Kv[:, 0, 1] * Xc[:, 1] / Xc[:, 2] + Kv[:, 0, 2]
        v = Kv[:, 1, 1] * Xc[:, 1] / Xc[:, 2] + Kv[:, 1, 2]
        err = np.hypot(u - tracks.pixels[:, 0], v - tracks.pixels[:, 1])
    return np.where(Xc[:, 2] > 0, err, np.inf)


def ray_angle_deg(d_a: np.ndarray, d_b: np.ndarray) -> np.ndarray:
    """``[n]`` angle in degrees between viewing directions ``[n, 3]`` (the parallax where the
    rays meet; defined, as 0, for parallel rays that never do)."""
    norms = np.linalg.norm(d_a, axis=1) * np.linalg.norm(d_b, axis=1)
    cos = np.einsum("ni,ni->n", d_a, d_b) / norms
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _widest_views(rows: np.ndarray, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per track, the two observing views whose camera centres are farthest apart."""
    dist = np.linalg.norm(centres[:, None, :] - centres[None, :, :], axis=-1)
    seen = rows >= 0
    # +1 so that coincident centres still pick two distinct observing views
    score = (dist + 1.0)[None] * (seen[:, :, None] & seen[:, None, :])
    n_views = rows.shape[1]
    score[:, np.arange(n_views), np.arange(n_views)] = 0.0
    flat = score.reshape(len(rows), -1).argmax(axis=1)
    return flat // n_views, flat % n_views


def _midpoint(C_a: np.ndarray, C_b: np.ndarray, d_a: np.ndarray, d_b: np.ndarray) -> np.ndarray:
    """``[n, 3]`` midpoints of the closest points of rays ``C + s d`` (world frame).

    Parallel rays (no parallax: the 2x2 normal equations are singular) come back as NaN.
    """
    w = C_a - C_b
    a, b, c = (np.einsum("ni,ni->n", d_a, d_a), np.einsum("ni,ni->n", d_a, d_b),
               np.einsum("ni,ni->n", d_b, d_b))
    d, e = np.einsum("ni,ni->n", d_a, w), np.einsum("ni,ni->n", d_b, w)
    det = a * c - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        ok = det > 1e-12 * a * c
        s = np.where(ok, (b * e - c * d) / det, np.nan)
        t = np.where(ok, (a * e - b * d) / det, np.nan)
    return 0.5 * (C_a + s[:, None] * d_a + C_b + t[:, None] * d_b)
