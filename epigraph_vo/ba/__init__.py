"""Local bundle adjustment: a sliding window over the last keyframes, solved with gtsam.

``make_bundle_adjuster(cfg.ba)`` builds a :class:`LocalBundleAdjuster`; feed it keyframes, matches
and relative poses, call ``optimize()`` per keyframe, and read the refined ``BAResult.poses``.
"""
from __future__ import annotations

from epigraph_vo.ba.adjuster import BAError, LocalBundleAdjuster
from epigraph_vo.ba.result import BAProfile, BAResult
from epigraph_vo.ba.tracks import PairMatches, Tracks, build_tracks
from epigraph_vo.ba.triangulation import Landmarks, reprojection_errors, triangulate_tracks


def make_bundle_adjuster(cfg) -> LocalBundleAdjuster:
    """A :class:`LocalBundleAdjuster` from the config's ``ba`` section (a ``BAConfig``)."""
    return LocalBundleAdjuster(
        window=cfg.window, pixel_sigma=cfg.pixel_sigma, huber_k=cfg.huber_k,
        max_iterations=cfg.max_iterations,
        relative_error_tol=cfg.relative_error_tol,
        relative_pose_sigma=cfg.relative_pose_sigma,
        default_rot_sigma_deg=cfg.default_rot_sigma_deg,
        default_trans_sigma_rel=cfg.default_trans_sigma_rel, anchor_sigma=cfg.anchor_sigma,
        min_landmarks=cfg.min_landmarks, min_parallax_deg=cfg.min_parallax_deg,
        reproj_outlier_px=cfg.reproj_outlier_px, gate_px=cfg.gate_px,
        resolve_after_rejection=cfg.resolve_after_rejection, max_landmarks=cfg.max_landmarks,
        track_cell_px=cfg.track_cell_px, anchor_keyframes=cfg.anchor_keyframes)


__all__ = [
    "LocalBundleAdjuster", "BAError", "BAResult", "BAProfile", "PairMatches", "Tracks",
    "build_tracks",
    "Landmarks", "triangulate_tracks", "reprojection_errors", "make_bundle_adjuster",
]
