"""Edges of the epipolar graph: k nearest neighbours in image 1, and the paper's ablation variants.

Pure torch (CPU and GPU): PyG's ``knn_graph`` needs pyg-lib or torch-cluster. The exact k-NN
buckets the points in a uniform grid and compares each point only with the 3x3 cells around it;
a point whose k-th neighbour could lie outside those cells is answered by brute force, in row
blocks of at most ``block_elems`` distances, so memory stays bounded for any M.

Edges follow PyG's ``source_to_target`` flow: ``edge_index[0]`` is the neighbour ``j``,
``edge_index[1]`` the centre ``i`` that receives its message; each centre's edges are contiguous
and ordered nearest first.
"""
from __future__ import annotations

import torch

from epigraph_vo.errors import EpigraphError

VARIANTS = ("knn", "soft", "mutual", "radius")
CELL_FILL = 4.0  # expected points per grid cell: 3x3 cells hold ~36, enough for k <= ~12
BLOCK_ELEMS = 1 << 22  # distances held at once (16 MiB of float32)
CHUNK_ROWS = 1024  # grid queries per chunk: each chunk's table is padded to its widest block
MAX_BLOCK = 4096  # candidates of one 3x3 block beyond which brute force is as cheap


class GraphEdgeError(EpigraphError):
    """An unknown edge variant or bad points."""


def brute_force_knn(points: torch.Tensor, k: int, queries: torch.Tensor | None = None,
                    block_elems: int = BLOCK_ELEMS):
    """k nearest other points of ``points[queries]`` by blocked brute force: ``(idx, dist2)``,
    both ``[Q, k]``."""
    m = points.shape[0]
    queries = torch.arange(m, device=points.device) if queries is None else queries
    rows = max(1, block_elems // max(m, 1))
    idx, dist = [], []
    for start in range(0, len(queries), rows):
        q = queries[start:start + rows]
        # no |a|^2 + |b|^2 - 2ab shortcut: it cancels catastrophically for close points
        d2 = torch.cdist(points[q], points, compute_mode="donot_use_mm_for_euclid_dist").square_()
        d2[torch.arange(len(q), device=points.device), q] = float("inf")  # never its own neighbour
        d, i = torch.topk(d2, k, dim=1, largest=False, sorted=True)
        idx.append(i)
        dist.append(d)
    if not idx:
        return (torch.zeros(0, k, dtype=torch.long, device=points.device),
                torch.zeros(0, k, dtype=points.dtype, device=points.device))
    return torch.cat(idx), torch.cat(dist)


def _grid(points: torch.Tensor):
    """A uniform grid over the points: cell size ``h``, origin ``lo``, shape ``(gx, gy)`` and
    each point's cell ``[M, 2]``."""
    lo, hi = points.min(0).values, points.max(0).values
    extent = (hi - lo).clamp_min(1e-9)
    h = torch.sqrt(CELL_FILL * extent.prod() / points.shape[0])
    h = torch.maximum(h, extent.max() / 4096)  # a collinear set must not explode the grid
    shape = torch.ceil(extent / h).long().clamp_min(1)
    cells = torch.minimum(((points - lo) / h).long(), shape - 1)
    return h, lo, shape, cells


def _search_radius(points, h, lo, shape, cells) -> torch.Tensor:
    """``[M]``: distance from each point to the edge of its 3x3 block of cells; no point lies
    beyond the grid, so a side on the grid border never limits it."""
    below = points - (lo + cells * h)
    above = lo + (cells + 1) * h - points
    below = torch.where(cells == 0, float("inf"), below)
    above = torch.where(cells == shape - 1, float("inf"), above)
    return h + torch.minimum(below, above).min(1).values


def _cell_ranges(cells: torch.Tensor, shape: torch.Tensor):
    """Sort the points by row-major cell: ``(order [M], first [M, 3], length [M, 3])``, where row
    ``r`` of a point's 3x3 block is the sorted range ``first[:, r] + [0, length[:, r])``."""
    gx, gy = int(shape[0]), int(shape[1])
    cell_id = cells[:, 1] * gx + cells[:, 0]
    order = torch.argsort(cell_id)
    counts = torch.bincount(cell_id, minlength=gx * gy)
    ends = torch.cumsum(counts, 0)
    starts = ends - counts
    # the three cells of one grid row are contiguous in row-major order
    rows = cells[:, 1:2] + torch.tensor([-1, 0, 1], device=cells.device)
    valid = (rows >= 0) & (rows < gy)
    rows = rows.clamp(0, gy - 1)
    first = starts[rows * gx + (cells[:, 0:1] - 1).clamp_min(0)]
    length = torch.where(valid, ends[rows * gx + (cells[:, 0:1] + 1).clamp_max(gx - 1)] - first, 0)
    return order, first, length


def _block_positions(first: torch.Tensor, length: torch.Tensor, width: int):
    """``[Q, width]`` int32 sorted positions of each query's candidates and the mask of real ones.

    Slot ``s`` reads row range 0, then 1, then 2: ``first_0 + s``, shifted by the gap to the next
    range once ``s`` passes a range's end (int32: half the memory traffic of int64 indices).
    """
    f, n = first.int(), length.int()
    slot = torch.arange(width, dtype=torch.int32, device=first.device)[None, :]
    end0, end1 = n[:, 0:1], n[:, 0:1] + n[:, 1:2]
    pos = f[:, 0:1] + slot
    pos += (slot >= end0) * (f[:, 1:2] - f[:, 0:1] - end0)
    pos += (slot >= end1) * (f[:, 2:3] - f[:, 1:2] - n[:, 1:2])
    return pos, slot < end1 + n[:, 2:3]


def _sorted_block_knn(ps: torch.Tensor, first: torch.Tensor, length: torch.Tensor, k: int,
                      rows: int):
    """k-NN of sorted points ``ps [M, 2]`` among their 3x3-block candidates, ``rows`` queries at
    a time, each chunk padded only to its own widest block: ``(sorted idx, dist2)``, ``[M, k]``."""
    m = ps.shape[0]
    total = length.sum(1)
    idx, dist = [], []
    for start in range(0, m, rows):
        stop = min(start + rows, m)
        pos, real = _block_positions(first[start:stop], length[start:stop],
                                     max(int(total[start:stop].max()), k))
        pos = pos.clamp_max_(m - 1)
        q = ps[start:stop]
        d2 = (q[:, 0:1] - ps[:, 0][pos]).square_() + (q[:, 1:2] - ps[:, 1][pos]).square_()
        own = pos == torch.arange(start, stop, dtype=torch.int32, device=ps.device)[:, None]
        d2.masked_fill_(own | ~real, float("inf"))
        d, slot = torch.topk(d2, k, dim=1, largest=False, sorted=True)
        idx.append(torch.gather(pos, 1, slot).long())
        dist.append(d)
    return torch.cat(idx), torch.cat(dist)


def grid_knn(points: torch.Tensor, k: int, block_elems: int = BLOCK_ELEMS):
    """Exact k nearest other points of each point: ``(idx [M, k] long, dist2 [M, k])``, nearest
    first.

    points: ``[M, 2]``; ``k`` must be < M. Grid search where it is provably exact (the k-th
    distance is within the 3x3 block around the point), brute force for the other points.
    Queries run in cell order, in chunks padded to their own widest block: neighbouring queries
    read the same memory, and one crowded cell does not widen every other query's table.
    """
    m = points.shape[0]
    h, lo, shape, cells = _grid(points)
    order, first, length = _cell_ranges(cells, shape)
    widest = int(length.sum(1).max())
    if widest > MAX_BLOCK or widest < k + 1:  # heavy clusters: the grid saves nothing
        return brute_force_knn(points, k, block_elems=block_elems)
    rows = max(1, min(CHUNK_ROWS, block_elems // widest))
    idx_s, dist_s = _sorted_block_knn(points[order], first[order], length[order], k, rows)
    idx, dist = torch.empty_like(idx_s), torch.empty_like(dist_s)
    idx[order], dist[order] = order[idx_s], dist_s  # back from cell order to input order
    exact = dist[:, -1] <= _search_radius(points, h, lo, shape, cells) ** 2
    fix = torch.nonzero(~exact).reshape(-1)
    if len(fix):
        idx[fix], dist[fix] = brute_force_knn(points, k, fix, block_elems)
    return idx, dist


def knn_indices(points: torch.Tensor, k: int, block_elems: int = BLOCK_ELEMS):
    """The ``min(k, M - 1)`` nearest other points of every point: ``(idx [M, k], dist2 [M, k])``."""
    m = points.shape[0]
    k = min(int(k), m - 1)
    if k <= 0:
        return (torch.zeros(m, 0, dtype=torch.long, device=points.device),
                torch.zeros(m, 0, dtype=points.dtype, device=points.device))
    if m * m <= block_elems // 4:  # small sets: one distance matrix is cheapest
        return brute_force_knn(points, k, block_elems=block_elems)
    return grid_knn(points, k, block_elems)


def _edges(idx: torch.Tensor) -> torch.Tensor:
    """``[M, k]`` neighbour table -> ``edge_index [2, M k]`` (neighbour -> centre)."""
    m, k = idx.shape
    centre = torch.arange(m, device=idx.device).repeat_interleave(k)
    return torch.stack([idx.reshape(-1), centre])


def _mutual(idx: torch.Tensor) -> torch.Tensor:
    """Mask ``[M, k]``: ``j`` is in the k-NN of ``i`` and ``i`` is in the k-NN of ``j``."""
    centre = torch.arange(idx.shape[0], device=idx.device)[:, None, None]
    return (idx[idx] == centre).any(-1)


def knn_edges(points: torch.Tensor, k: int = 6, variant: str = "knn", radius: float = 0.05,
              sigma: float = 0.02, max_neighbors: int = 32, block_elems: int = BLOCK_ELEMS):
    """Edges over ``points [M, 2]``: ``(edge_index [2, E] long, edge_weight [E] float32)``.

    - ``knn``: the ``k`` nearest neighbours of each node, weight 1.
    - ``soft``: the same edges weighted ``exp(-d^2 / (2 sigma^2))``.
    - ``mutual``: only pairs that are in each other's k-NN, weight 1.
    - ``radius``: neighbours closer than ``radius`` (at most ``max_neighbors``), weight 1.
    Distances, ``radius`` and ``sigma`` are in the units of ``points`` (normalized coordinates).
    """
    if variant not in VARIANTS:
        raise GraphEdgeError(f"unknown graph.variant '{variant}' (known: {', '.join(VARIANTS)})")
    if points.ndim != 2 or points.shape[1] != 2:
        raise GraphEdgeError(f"points must be [M, 2], got {tuple(points.shape)}")
    idx, d2 = knn_indices(points, max_neighbors if variant == "radius" else k, block_elems)
    ones = torch.ones(idx.numel(), dtype=torch.float32, device=points.device)
    if variant == "knn":
        return _edges(idx), ones
    if variant == "soft":
        return _edges(idx), torch.exp(-d2 / (2.0 * sigma * sigma)).reshape(-1).float()
    keep = (_mutual(idx) if variant == "mutual" else d2 < radius * radius).reshape(-1)
    return _edges(idx)[:, keep], ones[keep]
