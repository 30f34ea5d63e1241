"""Solved landmark positions carried from one window to the next, as initial values.

Consecutive windows share all but one keyframe, so most tracks of a window were solved in the
previous one; starting them there instead of re-triangulating lets Levenberg-Marquardt converge
in a few iterations. A landmark is found again through any of its keypoints, keyed by keyframe
id and pixel cell (the identity used to chain tracks).
"""
from __future__ import annotations

import numpy as np

from epigraph_vo.ba.tracks import Tracks

_ID_SHIFT = 42  # above the two 21-bit pixel-cell coordinates


class PointMemory:
    """World points ``[3]`` (m) of the last solved window, by keypoint."""

    def __init__(self):
        self._keys = np.zeros(0, dtype=np.int64)  # sorted
        self._points = np.zeros((0, 3))

    def __len__(self) -> int:
        return len(self._keys)

    def store(self, tracks: Tracks, points: np.ndarray, kf_ids: list[int]) -> None:
        """Remember ``points`` ``[n_tracks, 3]`` under every keypoint of their tracks."""
        keys = _keys(tracks, kf_ids)
        keys, first = np.unique(keys, return_index=True)
        self._keys, self._points = keys, np.asarray(points, dtype=float)[tracks.track[first]]

    def recall(self, tracks: Tracks, kf_ids: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """``([n_tracks, 3] points, [n_tracks] bool found)`` for the tracks seen before."""
        points = np.full((tracks.n_tracks, 3), np.nan)
        found = np.zeros(tracks.n_tracks, dtype=bool)
        if len(self._keys) == 0 or len(tracks) == 0:
            return points, found
        keys = _keys(tracks, kf_ids)
        pos = np.clip(np.searchsorted(self._keys, keys), 0, len(self._keys) - 1)
        hit = self._keys[pos] == keys
        points[tracks.track[hit]] = self._points[pos[hit]]
        found[tracks.track[hit]] = True
        return points, found

    def clear(self) -> None:
        self.__init__()


def _keys(tracks: Tracks, kf_ids: list[int]) -> np.ndarray:
    ids = np.asarray(kf_ids, dtype=np.int64)[tracks.view]
    return (ids << _ID_SHIFT) | tracks.cells
