"""Frame spacing: the paper's image sampling, ``d = round(f * s)`` frames apart for ``s`` seconds.

A sequence is any iterable of :class:`~epigraph_vo.data.frame.Frame` (a KITTI sequence, a bag);
these helpers read it once, in order, so they work for bags that can only be iterated.
"""
from __future__ import annotations

from typing import Iterable, Iterator

import numpy as np

from epigraph_vo.data.kitti import frame_offset

DEFAULT_RATE_HZ = 10.0  # KITTI's camera rate, used when a sequence is too short to tell


class StridedFrames:
    """Every ``step``-th frame of ``frames`` from frame ``start``, among its first ``limit``
    (0 = all).

    Iterable again and again (each pass re-reads ``frames``); ``len`` serves the progress bar.
    """

    def __init__(self, frames: Iterable, step: int, limit: int = 0, start: int = 0):
        self.frames, self.step, self.start = frames, max(1, int(step)), max(0, int(start))
        total = len(frames) if hasattr(frames, "__len__") else None
        self.limit = min(limit, total) if limit > 0 and total is not None else (limit or total)

    def __len__(self) -> int:
        return 0 if not self.limit or self.limit <= self.start else \
            (self.limit - 1 - self.start) // self.step + 1

    def __iter__(self) -> Iterator:
        for i, frame in enumerate(self.frames):
            if self.limit and i >= self.limit:
                return
            if i >= self.start and (i - self.start) % self.step == 0:
                yield frame


def start_frames(offset: int, starts: int) -> list[int]:
    """The first frames of ``starts`` streams ``offset`` frames apart, spread evenly over the
    first ``offset`` frames (``[0]`` for one; at most ``offset`` of them: a stream from frame
    ``offset`` would be the one from 0, a frame shorter)."""
    n = max(1, min(int(starts), int(offset)))
    return sorted({int(round(j * offset / n)) for j in range(n)})


def rate_hz_of(frames, gt_stamps: np.ndarray | None = None) -> float:
    """Frames per second: the sequence's own ``rate_hz``, else from the stamps (median step)."""
    rate = getattr(frames, "rate_hz", None)
    if rate:
        return float(rate)
    stamps = gt_stamps if gt_stamps is not None and len(gt_stamps) > 1 else None
    if stamps is None:
        stamps = np.array([f.stamp for f in frames])
    steps = np.diff(np.sort(np.asarray(stamps, dtype=float)))
    steps = steps[steps > 0]
    return float(1.0 / np.median(steps)) if len(steps) else DEFAULT_RATE_HZ


def offsets_for(spacings: Iterable[float], rate_hz: float) -> list[int]:
    """The frame offset ``d`` of each spacing (seconds) at ``rate_hz``."""
    return [frame_offset(rate_hz, float(s)) for s in spacings]


def sample_pairs(n_frames: int, offset: int, max_pairs: int) -> list[tuple[int, int]]:
    """Up to ``max_pairs`` pairs ``(i, i + offset)`` spread evenly along ``n_frames`` (0 = all)."""
    starts = np.arange(max(n_frames - offset, 0))
    if 0 < max_pairs < len(starts):
        starts = starts[np.unique(np.linspace(0, len(starts) - 1, max_pairs).round().astype(int))]
    return [(int(i), int(i) + offset) for i in starts]


def read_frames(frames: Iterable, wanted: set[int], limit: int = 0) -> tuple[np.ndarray, dict]:
    """One pass: the stamps ``[N]`` of every frame, and the frames whose index is in ``wanted``."""
    stamps, kept = [], {}
    for i, frame in enumerate(frames):
        if limit and i >= limit:
            break
        stamps.append(float(frame.stamp))
        if i in wanted:
            kept[i] = frame
    return np.array(stamps), kept
