"""Relative scale from landmarks: a pair's length from the points it shares with the pair before it."""
from __future__ import annotations

import numpy as np

LANDMARK_MIN_PARALLAX_DEG = 1.0  # a point's two rays must part by this much for its depth to count
LANDMARK_MIN_POINTS = 8  # relative scale: points seen in both pairs, at least


def relative_length(landmarks: tuple[np.ndarray, np.ndarray], kpts0: np.ndarray, x1: np.ndarray,
                    x2: np.ndarray, R: np.ndarray, t: np.ndarray) -> tuple[float, float] | None:
    """The metric length of a keyframe-to-frame pair from the points it shares with the pair that
    made the keyframe, or None: ``(length, relative 1-sigma)``.

    landmarks: the keyframe's (keypoints in its image, their depths in metres in its camera);
    kpts0 ``[N, 2]``: this pair's keypoints in the keyframe's image (the same detections, so equal
    coordinates are the same point); x1, x2: their normalized points; ``X_2 = R X_1 + t``,
    ``|t| = 1``. Each shared point's depth in metres over its depth with a unit baseline is one
    draw of the length: their median, and the spread of their logs as the 1-sigma. This is how a
    monocular odometry keeps its scale where nothing else measures it (the road out of view, a
    second between frames), up to the drift of that chain.
    """
    kp, depth_m = landmarks
    if len(kp) == 0 or len(kpts0) == 0:
        return None
    index = {tuple(k): i for i, k in enumerate(np.asarray(kp, dtype=np.float32))}
    pairs = [(j, index[tuple(k)]) for j, k in enumerate(np.asarray(kpts0, dtype=np.float32)) if tuple(k) in index]
    if len(pairs) < LANDMARK_MIN_POINTS:
        return None
    mine, theirs = (np.array(c) for c in zip(*pairs))
    t = np.asarray(t, dtype=float)
    z1 = triangulated_depths(x1[mine], x2[mine], R, t / np.linalg.norm(t))
    ratio = depth_m[theirs] / z1
    ratio = ratio[np.isfinite(ratio) & (ratio > 0)]
    if len(ratio) < LANDMARK_MIN_POINTS:
        return None
    logs = np.log(ratio)
    centre = float(np.median(logs))
    return float(np.exp(centre)), float(1.4826 * np.median(np.abs(logs - centre)))


def triangulated_depths(x1: np.ndarray, x2: np.ndarray, R: np.ndarray, t: np.ndarray,
                        camera: int = 1) -> np.ndarray:
    """Depths in camera 1 (or 2) with a unit baseline; NaN where a point is behind either camera
    or its rays part by less than ``LANDMARK_MIN_PARALLAX_DEG``."""
    from epigraph_vo.geometry.epipolar import triangulate_depths

    z1, z2 = triangulate_depths(R, t, x1, x2)
    r1 = np.asarray(x1, dtype=float) @ R.T  # ray 1 in camera 2
    r2 = np.asarray(x2, dtype=float)
    cos = (r1 * r2).sum(1) / (np.linalg.norm(r1, axis=1) * np.linalg.norm(r2, axis=1))
    ok = (z1 > 0) & (z2 > 0) & (cos < np.cos(np.radians(LANDMARK_MIN_PARALLAX_DEG)))
    return np.where(ok, z1 if camera == 1 else z2, np.nan)
