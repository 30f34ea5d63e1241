"""The front end's health on ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, 1 Hz).

Levels (``ros.diagnostics_*`` are the N and T of the README):

- ERROR: no frame processed for ``ros.diagnostics_idle_s`` (T) seconds (no input, or stuck, or
  every image unreadable: then the message says why);
- WARN: ``ros.diagnostics_lost_frames`` (N) lost frames in a row, or frames dropped since the
  last report: their stamps did not increase, or (``every_frame``) the queue was full, or the
  image could not be used (an unsupported encoding, a broken layout, another size than
  camera_info's). Under ``latest`` skipping to the newest image is the policy, so those queue
  drops are counted, not warned;
- OK: tracking.

:class:`FrontendStats` is written by the callbacks and the worker and read by the timer;
:func:`health` is a plain function of a snapshot, so the levels are tested without a clock.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field, replace

from epigraph_vo.odometry.estimate import FALLBACKS

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels (bytes on the wire)


@dataclass
class Snapshot:
    """Counters since activation, and the wall time (monotonic s) of the last events."""

    received: int = 0
    processed: int = 0
    dropped_queue: int = 0  # images pushed out of a full queue
    dropped_stamp: int = 0  # images whose stamp was not after the last (stale, duplicate)
    restarts: int = 0  # new trajectories where the stamps jumped back (a looped bag)
    skipped: int = 0  # images that could not be used: encoding, layout, size (last_skipped: why)
    last_skipped: str = ""
    lost: int = 0
    lost_in_a_row: int = 0
    by_fallback: int = 0  # poses from past the first two references: guided, a runner-up, the motion model
    by_motion_model: int = 0  # poses that are the predicted motion refined (OdometryEstimate.tracked_by)
    described_ahead: int = 0  # odometry.overlap: frames whose features the prefetch thread had ready
    last_tracked_by: str = ""
    waiting_for_camera_info: bool = False
    last_processed: float = 0.0  # monotonic s; activation time until the first frame
    last_inliers: int = 0
    last_latency_ms: float = float("nan")  # image stamp -> publish, on the node's clock
    last_processing_ms: float = float("nan")
    ba_window_ms: float = float("nan")
    at: float = 0.0  # monotonic s of the snapshot


@dataclass
class FrontendStats:
    """Thread-safe counters of one activation."""

    _s: Snapshot = field(default_factory=Snapshot)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self):
        self._s.last_processed = time.monotonic()

    def count(self, **increments) -> None:
        with self._lock:
            for key, n in increments.items():
                setattr(self._s, key, getattr(self._s, key) + n)

    def set(self, **values) -> None:
        with self._lock:
            for key, value in values.items():
                setattr(self._s, key, value)

    def processed(self, est, latency_ms: float, ba_window_ms: float) -> None:
        with self._lock:
            s = self._s
            s.processed += 1
            s.lost += int(est.lost)
            s.lost_in_a_row = s.lost_in_a_row + 1 if est.lost else 0
            s.by_fallback += int(est.tracked_by in FALLBACKS)
            s.by_motion_model += int(est.tracked_by == "predicted motion")
            s.described_ahead += int("prefetch_wait" in est.timing_ms)
            s.last_tracked_by = est.tracked_by
            s.last_processed = time.monotonic()
            s.last_inliers = est.n_inliers
            s.last_latency_ms, s.last_processing_ms = latency_ms, est.timing_ms.get("total", float("nan"))
            s.ba_window_ms = ba_window_ms

    def snapshot(self) -> Snapshot:
        with self._lock:
            return replace(self._s, at=time.monotonic())


def tracking_state(s: Snapshot) -> str:
    if s.waiting_for_camera_info:
        return "waiting for camera_info"
    if s.processed == 0:
        return "images unusable" if s.skipped else "waiting for images"
    return "lost" if s.lost_in_a_row else "tracking"


def health(now: Snapshot, before: Snapshot, lost_frames: int, idle_s: float,
           queue_drops_warn: bool = True) -> tuple[int, str]:
    """``(level, message)`` from the snapshot ``now`` and the one of the previous report;
    ``queue_drops_warn``: whether a full queue is a fault (``every_frame``) or the policy."""
    idle = now.at - now.last_processed
    skipped = now.skipped - before.skipped
    if idle >= idle_s:
        why = f"; images skipped: {now.last_skipped}" if skipped > 0 else ""
        return ERROR, f"no frame processed for {idle:.1f} s ({tracking_state(now)}){why}"
    dropped = now.dropped_stamp - before.dropped_stamp
    if queue_drops_warn:
        dropped += now.dropped_queue - before.dropped_queue
    if now.lost_in_a_row >= lost_frames:
        return WARN, f"tracking lost for {now.lost_in_a_row} frames"
    if now.restarts > before.restarts:  # its jumped frame is among the dropped, and this says why
        return WARN, "trajectory restarted at the origin: the stamps jumped back (a looped bag?)"
    if dropped > 0:
        return WARN, f"dropping frames: {dropped} since the last report"
    if skipped > 0:
        return WARN, f"skipping images: {skipped} since the last report ({now.last_skipped})"
    return OK, tracking_state(now)


def rate(now: Snapshot, before: Snapshot, key: str) -> float:
    """Events per second of counter ``key`` between two snapshots."""
    dt = now.at - before.at
    return (getattr(now, key) - getattr(before, key)) / dt if dt > 0 else 0.0


def key_values(now: Snapshot, before: Snapshot, solver: str, ba: bool,
               overlap: bool = False) -> list[tuple[str, str]]:
    """The DiagnosticStatus values, in the order a reader scans them."""
    values = [
        ("input rate (Hz)", f"{rate(now, before, 'received'):.2f}"),
        ("processing rate (Hz)", f"{rate(now, before, 'processed'):.2f}"),
        ("latency stamp to publish (ms)", f"{now.last_latency_ms:.1f}"),
        ("processing time (ms)", f"{now.last_processing_ms:.1f}"),
        ("frames received", str(now.received)),
        ("frames processed", str(now.processed)),
        ("frames dropped (queue full)", str(now.dropped_queue)),
        ("frames dropped (stamp not increasing)", str(now.dropped_stamp)),
        ("trajectories restarted (stamps jumped back)", str(now.restarts)),
        ("images skipped (unusable)", str(now.skipped)),
        ("last image skipped because", now.last_skipped or "n/a"),
        ("frames lost", str(now.lost)),
        ("frames lost in a row", str(now.lost_in_a_row)),
        ("frames tracked past the keyframe and the previous frame", str(now.by_fallback)),
        ("frames from the motion model", str(now.by_motion_model)),
        ("last frame tracked by", now.last_tracked_by or "n/a"),
        ("tracking state", tracking_state(now)),
        ("inliers in the last pair", str(now.last_inliers)),
        ("solver", solver),
    ]
    if ba:
        values.append(("BA window time (ms)", f"{now.ba_window_ms:.1f}"))
    if overlap:
        values.append(("frames described ahead (odometry.overlap)", str(now.described_ahead)))
    return values


def diagnostic_array(stamp, name: str, hardware_id: str, level: int, message: str, values):
    """diagnostic_msgs/DiagnosticArray with one status."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    status = DiagnosticStatus(level=bytes([level]), name=name, message=message, hardware_id=hardware_id,
                              values=[KeyValue(key=k, value=v) for k, v in values])
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array
