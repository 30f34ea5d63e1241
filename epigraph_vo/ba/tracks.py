"""Landmark tracks: matches between keyframe pairs chained into multi-view tracks.

A keypoint is identified by its keyframe and its pixel position quantized to a cell of ``cell_px``
pixels. The same SIFT detection matched in pairs (i, j) and (j, k) has identical coordinates in j,
so it becomes one node; a detector-free matcher (LoFTR) chains where its positions fall in one
cell. Nodes joined by a match are merged with union-find (the connected components of the match
graph). A track that lands on two keypoints of one keyframe is ambiguous and dropped.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

_CELL_BITS = 21  # per pixel coordinate: +-1M cells, far beyond any image
_VIEW_SHIFT = 2 * _CELL_BITS


@dataclass(frozen=True)
class PairMatches:
    """Matched pixels ``(u, v)`` between two keyframes of the window (by window index)."""

    view_i: int
    view_j: int
    kpts_i: np.ndarray  # [N, 2] px in keyframe view_i
    kpts_j: np.ndarray  # [N, 2] px in keyframe view_j


@dataclass
class Tracks:
    """Landmark observations of a window, one row per observation, sorted by track then view.

    track: ``[M]`` int, landmark index in ``[0, n_tracks)``; view: ``[M]`` int, window index of the
    keyframe (0 = oldest); pixels: ``[M, 2]`` float ``(u, v)`` px; cells: ``[M]`` int64, the
    quantized pixel (with the keyframe, the keypoint's identity). n_ambiguous counts the tracks
    dropped for landing twice in one keyframe.
    """

    track: np.ndarray
    view: np.ndarray
    pixels: np.ndarray
    cells: np.ndarray
    n_tracks: int
    n_ambiguous: int = 0

    def __len__(self) -> int:
        return len(self.track)

    def lengths(self) -> np.ndarray:
        """``[n_tracks]`` number of keyframes observing each landmark."""
        return np.bincount(self.track, minlength=self.n_tracks)

    def surviving(self, keep_obs: np.ndarray, min_length: int = 2) -> np.ndarray:
        """``[n_tracks]`` bool: landmarks with ``min_length``+ views left in ``keep_obs``."""
        keep_obs = np.asarray(keep_obs, dtype=bool)
        return np.bincount(self.track[keep_obs], minlength=self.n_tracks) >= min_length

    def select(self, keep_obs: np.ndarray, min_length: int = 2) -> "Tracks":
        """Keep the observations ``keep_obs`` (``[M]`` bool), then only tracks of ``min_length``+
        views; the surviving landmarks are renumbered in their old order."""
        keep_tracks = self.surviving(keep_obs, min_length)
        keep_obs = np.asarray(keep_obs, dtype=bool) & keep_tracks[self.track]
        new_id = np.cumsum(keep_tracks) - 1
        return Tracks(new_id[self.track[keep_obs]], self.view[keep_obs], self.pixels[keep_obs],
                      self.cells[keep_obs], int(keep_tracks.sum()), self.n_ambiguous)

    def select_tracks(self, keep_tracks: np.ndarray) -> "Tracks":
        """Keep whole landmarks: ``keep_tracks`` is ``[n_tracks]`` bool."""
        return self.select(np.asarray(keep_tracks, dtype=bool)[self.track])

    def observation_matrix(self, n_views: int) -> np.ndarray:
        """``[n_tracks, n_views]`` int: each landmark's observation row per view, -1 if none."""
        rows = np.full((self.n_tracks, n_views), -1, dtype=np.int64)
        rows[self.track, self.view] = np.arange(len(self.track))
        return rows


def pixel_cells(pixels: np.ndarray, cell_px: float) -> np.ndarray:
    """``[N, 2]`` px -> ``[N]`` int64 codes of the ``cell_px`` cells the pixels fall in."""
    q = np.floor(np.asarray(pixels, dtype=float) / cell_px + 0.5).astype(np.int64)
    q = np.clip(q + (1 << (_CELL_BITS - 1)), 0, (1 << _CELL_BITS) - 1)
    return (q[:, 0] << _CELL_BITS) | q[:, 1]


def node_codes(view: int, cells: np.ndarray) -> np.ndarray:
    """Keypoint identity over the window: the window index and the pixel cell in one int64."""
    return (np.int64(view) << _VIEW_SHIFT) | cells


def build_tracks(pairs: Sequence[PairMatches], cell_px: float,
                 blocked: np.ndarray | None = None) -> Tracks:
    """Chain pairwise matches into tracks.

    pairs: matches between keyframes of one window; cell_px: quantization of keypoint positions;
    blocked: int64 :func:`node_codes` of keypoints rejected earlier as outliers, whose matches are
    ignored. Returns the tracks of two or more views.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    codes_i, codes_j, px_i, px_j = _match_nodes(pairs, cell_px, blocked)
    if len(codes_i) == 0:
        return _empty_tracks()
    codes = np.concatenate([codes_i, codes_j])
    nodes, first, inverse = np.unique(codes, return_index=True, return_inverse=True)
    n_edges = len(codes_i)
    adjacency = coo_matrix((np.ones(n_edges), (inverse[:n_edges], inverse[n_edges:])),
                           shape=(len(nodes), len(nodes)))
    _, labels = connected_components(adjacency, directed=False)
    pixels = np.concatenate([px_i, px_j])[first]
    return _tracks_from_components(nodes, labels, pixels)


def _match_nodes(pairs: Sequence[PairMatches], cell_px: float, blocked: np.ndarray | None):
    """Node codes and pixels of both ends of every usable match."""
    ci, cj, pi, pj = [], [], [], []
    for pair in pairs:
        if pair.view_i == pair.view_j or len(pair.kpts_i) == 0:
            continue
        kp_i = np.asarray(pair.kpts_i, dtype=float).reshape(-1, 2)
        kp_j = np.asarray(pair.kpts_j, dtype=float).reshape(-1, 2)
        ci.append(node_codes(pair.view_i, pixel_cells(kp_i, cell_px)))
        cj.append(node_codes(pair.view_j, pixel_cells(kp_j, cell_px)))
        pi.append(kp_i)
        pj.append(kp_j)
    if not ci:
        return (np.zeros(0, np.int64),) * 2 + (np.zeros((0, 2)),) * 2
    ci, cj, pi, pj = (np.concatenate(a) for a in (ci, cj, pi, pj))
    if blocked is not None and len(blocked):
        ok = ~(np.isin(ci, blocked) | np.isin(cj, blocked))
        ci, cj, pi, pj = ci[ok], cj[ok], pi[ok], pj[ok]
    return ci, cj, pi, pj


def _tracks_from_components(nodes: np.ndarray, labels: np.ndarray, pixels: np.ndarray) -> Tracks:
    """One track per connected component, minus those with two nodes in one keyframe."""
    views = nodes >> _VIEW_SHIFT
    cells = nodes & ((np.int64(1) << _VIEW_SHIFT) - 1)
    order = np.lexsort((views, labels))
    labels, views, cells, pixels = labels[order], views[order], cells[order], pixels[order]
    same_view = (labels[1:] == labels[:-1]) & (views[1:] == views[:-1])
    ambiguous = np.zeros(labels.max() + 1, dtype=bool)
    ambiguous[labels[1:][same_view]] = True
    n_labels = len(ambiguous)
    raw = Tracks(labels, views, pixels, cells, n_labels)
    kept = raw.select(~ambiguous[labels])
    kept.n_ambiguous = int(ambiguous.sum())
    return kept


def _empty_tracks() -> Tracks:
    return Tracks(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2)),
                  np.zeros(0, np.int64), 0)
