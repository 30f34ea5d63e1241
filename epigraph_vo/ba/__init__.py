"""Local bundle adjustment: a sliding window over the last keyframes, solved with gtsam.

Use, once per new keyframe ``k`` (previous keyframe ``p``; poses ``T_w_c``, CONVENTIONS.md)::

    ba = make_bundle_adjuster(cfg.ba)                 # once; imports gtsam
    ba.add_keyframe(k, ba.pose(p) @ T_rel, K)         # chained from p's *refined* pose
    ba.add_relative_pose(p, k, T_rel, cov)            # cov (tx ty tz rx ry rz) in camera p
    ba.add_matches(p, k, kpts_p, kpts_k)              # inlier pixels [N, 2]; more pairs chain
    result = ba.optimize()                            # never raises on geometry
    if result.ok:                                     # refined poses of the window's keyframes
        poses.update(result.poses)
    profile.add(result)                               # BAProfile -> timing.json "ba"

``result.skipped`` says why a window was not solved (it is logged at INFO).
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
