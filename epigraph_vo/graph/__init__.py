"""The epipolar graph (the paper's graph construction): nodes ``[x1_hat; x2_hat]`` consistent with
an initial ``E0`` (Sampson distance < tau), linked by k-NN in image 1."""
from epigraph_vo.graph.epipolar_graph import (FALLBACK_LOWEST_SAMPSON, EpipolarGraph,
                                              EpipolarGraphError, build_epipolar_graph,
                                              select_nodes)
from epigraph_vo.graph.initial import E0_METHODS, initial_essential
from epigraph_vo.graph.knn import VARIANTS, knn_edges, knn_indices
from epigraph_vo.graph.nodes import node_features

__all__ = [
    "EpipolarGraph", "EpipolarGraphError", "build_epipolar_graph", "select_nodes",
    "FALLBACK_LOWEST_SAMPSON", "initial_essential", "E0_METHODS", "knn_edges", "knn_indices",
    "VARIANTS", "node_features",
]
