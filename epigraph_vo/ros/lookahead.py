"""Which image to describe ahead under ``ros.processing_policy: latest`` (``odometry.overlap``).

Under ``latest`` the worker takes the newest image when it is free, and every image queued before
it is skipped. Describing each image on arrival would spend a core on descriptions that are thrown
away whenever the camera is faster than the node: at 30 Hz into a node that solves at 8 Hz, 41 %
of a core more for two frames more in 150 (docs/BENCHMARKS.md). So an image is described ahead
only where no newer one is expected before the worker is free: its arrival plus the camera's
period is past the worker's start plus its time per image (both smoothed). The estimate can be
wrong by a frame, which wastes a description, not a pose: the worker describes what it was not
given.
"""
from __future__ import annotations

import threading

SMOOTHING = 0.2  # weight of the newest interval in the camera's period and the worker's time per image


class Lookahead:
    """The camera's period and the worker's time per image, from the callback and the worker."""

    def __init__(self):
        self._lock = threading.Lock()
        self._period_s: float | None = None  # between images arriving
        self._frame_s: float | None = None  # the worker's time per image
        self._last_arrival: float | None = None
        self._busy_since: float | None = None  # when the worker took its image; None while idle

    def arrived(self, now: float) -> None:
        with self._lock:
            if self._last_arrival is not None:
                self._period_s = _smoothed(self._period_s, now - self._last_arrival)
            self._last_arrival = now

    def started(self, now: float) -> None:
        with self._lock:
            self._busy_since = now

    def finished(self, now: float) -> None:
        with self._lock:
            if self._busy_since is not None:
                self._frame_s = _smoothed(self._frame_s, now - self._busy_since)
            self._busy_since = None

    def worth_describing(self, now: float) -> bool:
        """Whether the image queued at ``now`` is likely the one the worker takes next: it is
        idle, nothing is known yet, or no newer image is expected before it is free."""
        with self._lock:
            if self._busy_since is None or self._period_s is None or self._frame_s is None:
                return True
            return now + self._period_s >= self._busy_since + self._frame_s


def _smoothed(previous: float | None, value: float) -> float:
    return value if previous is None else (1.0 - SMOOTHING) * previous + SMOOTHING * value
