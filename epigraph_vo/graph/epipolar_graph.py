"""The epipolar graph G2 of the paper: matches consistent with an initial ``E0``, linked by k-NN.

Steps: (1) normalize pixels with ``K^-1``; (2) ``E0`` from a minimal subset (``graph.e0_method``:
eight-point, a short RANSAC, or PoseLib's LO-RANSAC with a second hypothesis ``E1``); (3) keep
the nodes with Sampson distance ``d_i < tau``; (4) node features (``graph.node_features``: the
paper's coordinates, or the motion-free residuals of :mod:`epigraph_vo.graph.residuals`);
(5) k-NN edges among the kept nodes on ``x1_hat``.

Fallback: when fewer than ``min_nodes`` matches pass ``tau`` (a poor ``E0`` or a hard pair), the
``min_nodes`` matches of lowest Sampson distance are kept instead (all, if there are fewer) and
``fallback`` says ``"lowest_sampson"``; a graph is never empty.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from epigraph_vo.config import GraphConfig
from epigraph_vo.errors import EpigraphError
from epigraph_vo.geometry.camera import mean_focal, normalize_points
from epigraph_vo.graph.initial import initial_essential
from epigraph_vo.graph.knn import knn_edges
from epigraph_vo.graph.nodes import node_features
from epigraph_vo.graph.residuals import residual_features

NODE_FEATURES = ("coordinates", "residuals")

FALLBACK_LOWEST_SAMPSON = "lowest_sampson"


class EpipolarGraphError(EpigraphError):
    """Matches or intrinsics that cannot form an epipolar graph."""


@dataclass
class EpipolarGraph:
    """data: ``torch_geometric.data.Data`` with ``x [M, 6]`` float32 (``[:, :3]`` x1_hat,
    ``[:, 3:6]`` x2_hat, homogeneous; ``[M, 9]`` with extra features), ``edge_index [2, E]`` long
    (neighbour -> centre), ``edge_weight [E]`` float32 and ``kept [M]`` long indices into the
    input matches; ``E0 [1, 3, 3]`` float64). E0: ``[3, 3]`` with ``x2^T E0 x1 = 0``. sampson:
    ``[N]`` distance of every input match to E0 (squared normalized units). fallback: ``""`` or
    the fallback taken. hypotheses: E0 and E1 (:class:`~epigraph_vo.graph.consensus.Hypotheses`)
    with ``e0_method: poselib``, else None."""

    data: "torch_geometric.data.Data"  # noqa: F821 (imported lazily)
    E0: np.ndarray
    sampson: np.ndarray
    fallback: str = ""
    hypotheses: object = None

    @property
    def n_nodes(self) -> int:
        return int(self.data.num_nodes)


def _check(kpts0: np.ndarray, kpts1: np.ndarray, K0: np.ndarray, K1: np.ndarray, conf):
    for name, a in (("kpts0", kpts0), ("kpts1", kpts1)):
        if a.ndim != 2 or a.shape[1] != 2:
            raise EpipolarGraphError(f"{name} must be [N, 2] pixels, got {a.shape}")
    if len(kpts0) != len(kpts1) or (conf is not None and len(conf) != len(kpts0)):
        raise EpipolarGraphError(f"kpts0, kpts1, conf lengths differ: {len(kpts0)}, {len(kpts1)}, "
                                 f"{'-' if conf is None else len(conf)}")
    if not (np.isfinite(kpts0).all() and np.isfinite(kpts1).all()):
        raise EpipolarGraphError("matches contain NaN or infinite pixels")
    for name, K in (("K0", K0), ("K1", K1)):
        if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise EpipolarGraphError(f"{name} must be a 3x3 intrinsic matrix with fx, fy > 0")


def select_nodes(sampson: np.ndarray, tau: float, min_nodes: int) -> tuple[np.ndarray, str]:
    """Indices of the kept matches (ascending) and the fallback taken (``""`` for none)."""
    kept = np.flatnonzero(sampson < tau)
    if len(kept) >= min(min_nodes, len(sampson)):
        return kept, ""
    lowest = np.argsort(sampson, kind="stable")[:min_nodes]
    return np.sort(lowest), FALLBACK_LOWEST_SAMPSON


def build_epipolar_graph(kpts0: np.ndarray, kpts1: np.ndarray, K0: np.ndarray, K1: np.ndarray,
                         cfg: GraphConfig, conf: np.ndarray | None = None,
                         device: str | torch.device = "cpu", first=None) -> EpipolarGraph:
    """The epipolar graph of matches ``kpts0``, ``kpts1`` ``[N, 2]`` (pixels) of cameras
    ``K0``, ``K1``.

    ``conf [N]`` ranks matches for the eight-point ``E0`` and is an extra feature. ``first``:
    with ``e0_method: poselib``, a PoseLib estimate of these matches already made (it is E0).
    Raises :class:`EpipolarGraphError` for bad shapes, non-finite values, fewer than 8 matches
    or settings that do not fit together.
    """
    from torch_geometric.data import Data
    kpts0, kpts1 = np.asarray(kpts0, dtype=float), np.asarray(kpts1, dtype=float)
    K0, K1 = np.asarray(K0, dtype=float), np.asarray(K1, dtype=float)
    conf = None if conf is None else np.asarray(conf, dtype=float).reshape(-1)
    _check(kpts0, kpts1, K0, K1, conf)
    if len(kpts0) < 8:
        raise EpipolarGraphError(f"an epipolar graph needs at least 8 matches, got {len(kpts0)}")
    if cfg.node_features not in NODE_FEATURES:
        raise EpipolarGraphError(f"unknown graph.node_features '{cfg.node_features}' "
                                 f"(known: {', '.join(NODE_FEATURES)})")
    x1, x2 = normalize_points(kpts0, K0), normalize_points(kpts1, K1)
    hyp = None
    if cfg.e0_method == "poselib":
        from epigraph_vo.geometry.epipolar import sampson_distance
        from epigraph_vo.graph.consensus import consensus_hypotheses
        from epigraph_vo.matching.base import Matches

        matches = Matches(kpts0, kpts1, np.ones(len(kpts0)) if conf is None else conf)
        hyp = consensus_hypotheses(matches, K0, K1, cfg.e0_threshold_px, 0.999,
                                   cfg.e0_iterations, first)
        E0 = hyp.E0
        sampson = sampson_distance(E0, x1, x2)
    else:
        E0, sampson = initial_essential(x1, x2, conf, cfg.e0_method, cfg.e0_top,
                                        cfg.e0_iterations, cfg.tau, cfg.e0_seed, cfg.e0_pool)
    kept, fallback = select_nodes(sampson, cfg.tau, cfg.min_nodes)
    c = None if conf is None else conf[kept]
    if cfg.node_features == "residuals":
        focal = mean_focal(K0, K1)
        extra = residual_features(x1[kept], x2[kept], hyp.E0, hyp.E1, focal,
                                  cfg.e0_threshold_px, c)
        x = torch.from_numpy(np.concatenate([x1[kept], x2[kept], extra], axis=1)
                             .astype(np.float32)).to(device)
    else:
        x = node_features(x1[kept], x2[kept], c, cfg.extra_features, device)
    edge_index, edge_weight = knn_edges(x[:, :2], cfg.k, cfg.variant, cfg.radius, cfg.soft_sigma,
                                        cfg.radius_max_neighbors)
    data = Data(x=x, edge_index=edge_index, edge_weight=edge_weight,
                kept=torch.from_numpy(kept).long().to(device),
                E0=torch.from_numpy(np.asarray(E0, dtype=np.float64)[None]).to(device))
    return EpipolarGraph(data=data, E0=E0, sampson=sampson, fallback=fallback, hypotheses=hyp)
