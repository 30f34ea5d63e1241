"""Local mapping: keyframes go to sliding-window bundle adjustment, refined poses come back.

The tracker (``VisualOdometry``) hands each new keyframe to :class:`LocalMapper` as a
:class:`KeyframeEvent`. The mapper feeds the gtsam window (:mod:`epigraph_vo.ba`), optimizes, and
keeps the refined keyframe poses until the tracker collects them at the start of its next frame
(``collect``), so the keyframe buffer is only ever touched by the tracking thread.

- ``asynchronous=False`` (offline replay): each window is solved at once, so a replay is
  deterministic.
- ``asynchronous=True`` (the node): windows are solved on a worker thread, off the hot path; when
  keyframes arrive faster than BA, the worker solves the newest window and skips stale ones.

A refinement moves the newest refined keyframe by a correction ``C = T_refined @ inv(T_before)``;
keyframes the tracker created after that window was cut are moved by the same ``C``, so the
chain stays continuous.
"""
from __future__ import annotations

import logging
import threading
from dataclasses import dataclass

import numpy as np

from epigraph_vo.geometry import invert
from epigraph_vo.worker import Worker, take_all

log = logging.getLogger(__name__)


@dataclass
class KeyframeEvent:
    """A new keyframe and how it was measured from the previous one.

    T_rel: ``[4, 4]`` pose of the new keyframe in the previous one (metric, the scale policy's);
    covariance: ``[6, 6]`` of T_rel in the previous camera frame ``(t, rotation vector)``;
    kpts_prev, kpts_new: ``[N, 2]`` inlier matches in pixels.
    """

    prev_id: int
    new_id: int
    K: np.ndarray
    T_rel: np.ndarray
    covariance: np.ndarray
    kpts_prev: np.ndarray
    kpts_new: np.ndarray


class LocalMapper:
    """Owns the bundle adjuster and its per-window profile (``ba.window_ms`` and the rest)."""

    def __init__(self, ba_cfg, asynchronous: bool = False):
        from epigraph_vo.ba import BAProfile, make_bundle_adjuster

        self._make_adjuster = lambda: make_bundle_adjuster(ba_cfg)
        self.adjuster = self._make_adjuster()
        self.profile = BAProfile()
        self._lock = threading.Lock()  # guards _pending and the adjuster between the two threads
        self._pending: dict[int, np.ndarray] = {}
        self._worker = Worker("local_ba", self._adjust, take=take_all) if asynchronous else None

    # -- the tracker's side ----------------------------------------------------------------------

    def start(self, kf_id: int, T_odom_cam: np.ndarray, K: np.ndarray) -> None:
        """The first keyframe of a trajectory (after a start, a reset or a tracking loss)."""
        with self._lock:
            self.adjuster = self._make_adjuster()  # a new trajectory starts a new window
            self.adjuster.add_keyframe(kf_id, T_odom_cam, K)
            self._pending.clear()

    def submit(self, event: KeyframeEvent) -> None:
        if self._worker is None:
            self._adjust([event])
        else:
            self._worker.put(event)

    def collect(self) -> dict[int, np.ndarray]:
        """Refined ``T_odom_cam`` per keyframe id since the last call (the tracker applies them)."""
        with self._lock:
            out, self._pending = self._pending, {}
        return out

    def close(self) -> None:
        if self._worker is not None:
            self._worker.close()

    # -- the BA side (the worker thread when asynchronous) ---------------------------------------

    def _adjust(self, events: list[KeyframeEvent]) -> None:
        with self._lock:
            for ev in events:
                if ev.prev_id not in self.adjuster.keyframes:
                    log.debug("BA: keyframe %d has no predecessor in the window; restarting it", ev.new_id)
                    continue
                # chain from the refined predecessor, so the window starts from the refined trajectory
                self.adjuster.add_keyframe(ev.new_id, self.adjuster.pose(ev.prev_id) @ ev.T_rel, ev.K)
                self.adjuster.add_matches(ev.prev_id, ev.new_id, ev.kpts_prev, ev.kpts_new)
                self.adjuster.add_relative_pose(ev.prev_id, ev.new_id, ev.T_rel, ev.covariance)
            if not events or events[-1].new_id not in self.adjuster.keyframes:
                return
            result = self.adjuster.optimize()
            self.profile.add(result)
            if result.ok:
                self._pending.update({k: v.copy() for k, v in result.poses.items()})
            else:
                log.info("BA window skipped: %s", result.skipped)

    def timing(self) -> dict:
        """``{"ba": {window_ms: [...], residual_ms: [...], jacobian_ms: [...], ...}}`` for timing.json."""
        with self._lock:
            return {"ba": dict(self.profile.as_dict(), summary_ms=self.profile.summary())}


def apply_refinement(keyframes, refined: dict[int, np.ndarray]) -> np.ndarray | None:
    """Move the buffer's keyframes to their refined poses; newer ones follow the newest correction.

    Returns the correction ``C`` applied to poses newer than the newest refined keyframe (so the
    tracker can move its last pose too), or None when nothing was refined.
    """
    if not refined:
        return None
    frames = list(keyframes)
    ids = [kf.frame_id for kf in frames]
    newest = max((i for i in refined if i in ids), default=None)
    if newest is None:
        return None
    before = frames[ids.index(newest)].T_odom_cam
    correction = refined[newest] @ invert(before)
    for kf in frames:
        if kf.frame_id in refined:
            kf.T_odom_cam = refined[kf.frame_id].copy()
        elif kf.frame_id > newest:
            kf.T_odom_cam = correction @ kf.T_odom_cam
    return correction
