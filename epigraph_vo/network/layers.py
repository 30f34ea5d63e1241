"""Small building blocks of the relational pose network, bottom-up.

Every block works on a batch of epipolar graphs in PyTorch Geometric's packed form: node features
``h [M, H]`` over all ``M`` nodes of the batch, ``edge_index [2, E]``, ``edge_weight [E]`` and
``batch [M]`` (graph id of each node). Only torch fallbacks of PyG are used (no torch-scatter,
pyg-lib or torch-cluster).
"""
from __future__ import annotations

import torch
from torch import nn
from torch_geometric.nn import GATConv, GCNConv, GINConv
from torch_geometric.nn.conv.gcn_conv import gcn_norm
from torch_geometric.utils import softmax


def mlp(dims: list[int], last_activation: bool = False) -> nn.Sequential:
    """Linear layers ``dims[0] -> ... -> dims[-1]`` with LayerNorm + ReLU between them."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(dims[:-1], dims[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(dims) - 2 or last_activation:
            layers += [nn.LayerNorm(b), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


class NodeEncoder(nn.Module):
    """Lifts node features ``[M, F]`` (the 6-D ``[x1_hat; x2_hat]``, plus extras) to ``[M, H]``.

    ``inputs="coordinates"``: every column, with the flow ``x2 - x1`` appended (the most telling
    single cue for inliers on the motion seen in training). ``inputs="residuals"``: only the
    image-1 position ``x1_hat[:2]`` and the motion-free columns after ``[x1_hat; x2_hat]``
    (:mod:`epigraph_vo.graph.residuals`): nothing the encoder sees moves with the motion.
    ``inputs="fit"``: only those columns, each match's fit to its pair's hypotheses and its
    confidence; the position builds the graph's edges and nothing else. Where a match lies is a
    prior of the training scenes: on real highway pairs 10 frames apart the position-reading
    weights distrusted a third of the true inliers, most of them right of the image centre
    (docs/BENCHMARKS.md).
    """

    def __init__(self, in_features: int, hidden: int, inputs: str = "coordinates"):
        super().__init__()
        self.inputs = inputs
        width = {"coordinates": in_features + 2, "residuals": in_features - 4, "fit": in_features - 6}[inputs]
        self.net = mlp([width, hidden, hidden], last_activation=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.inputs == "fit":
            return self.net(x[:, 6:])
        if self.inputs == "residuals":
            return self.net(torch.cat([x[:, 0:2], x[:, 6:]], dim=-1))
        flow = x[:, 3:5] - x[:, 0:2]
        return self.net(torch.cat([x, flow], dim=-1))


def normalized_adjacency(edge_index: torch.Tensor, edge_weight: torch.Tensor | None,
                         num_nodes: int):
    """GCN's symmetric normalization ``D^-1/2 (A + I) D^-1/2``, computed once for all GCN layers.

    Returns ``(edge_index, weight)`` while gradients flow; without gradients (inference) a sparse
    CSR matrix ``[M, M]`` (row = receiving node) instead, whose product is ~3x faster on the CPU.
    """
    edge_index, weight = _gcn_norm(edge_index, edge_weight, num_nodes)
    if torch.is_grad_enabled():
        return edge_index, weight
    return _csr(edge_index, weight, num_nodes)


def _gcn_norm(edge_index: torch.Tensor, edge_weight: torch.Tensor | None, n: int):
    """PyG's ``gcn_norm`` with self loops of weight 1, in four tensor ops for the usual graph
    without self loops (k-NN never links a node to itself); PyG's own otherwise."""
    src, dst = edge_index
    if (src == dst).any():
        return gcn_norm(edge_index, edge_weight, n, add_self_loops=True)
    w = torch.ones(src.numel(), dtype=torch.float32, device=src.device) if edge_weight is None \
        else edge_weight
    dinv = torch.ones(n, dtype=w.dtype, device=w.device).index_add_(0, dst, w).rsqrt()
    loops = torch.arange(n, device=src.device)
    return (torch.cat([edge_index, torch.stack([loops, loops])], 1),
            torch.cat([dinv[src] * w * dinv[dst], dinv * dinv]))


def _csr(edge_index: torch.Tensor, weight: torch.Tensor, n: int) -> torch.Tensor:
    import warnings

    row, col = edge_index[1], edge_index[0]  # messages flow source (0) -> target (1)
    order = torch.argsort(row * n + col)
    crow = torch.zeros(n + 1, dtype=torch.long, device=row.device)
    crow[1:] = torch.cumsum(torch.bincount(row, minlength=n), 0)
    with warnings.catch_warnings():  # "sparse CSR support is in beta": we use only spmm
        warnings.simplefilter("ignore", UserWarning)
        return torch.sparse_csr_tensor(crow, col[order], weight[order], (n, n))


class GCNBlock(nn.Module):
    """Residual GCN layer on a pre-normalized adjacency: ``h + ReLU(LN(GCN(h)))``;
    ``adj`` is what :func:`normalized_adjacency` returns."""

    def __init__(self, hidden: int):
        super().__init__()
        self.conv = GCNConv(hidden, hidden, normalize=False)
        self.norm = nn.LayerNorm(hidden)

    def forward(self, h, adj):
        x = self.conv(h, *adj) if isinstance(adj, tuple) else self.conv(h, adj)
        return h + torch.relu(self.norm(x))


class GATBlock(nn.Module):
    """Residual multi-head graph attention (heads concatenated back to ``hidden``)."""

    def __init__(self, hidden: int, heads: int):
        super().__init__()
        if hidden % heads:
            raise ValueError(f"hidden ({hidden}) must be divisible by gat_heads ({heads})")
        self.conv = GATConv(hidden, hidden // heads, heads=heads, edge_dim=1)
        self.norm = nn.LayerNorm(hidden)

    def forward(self, h, edge_index, edge_weight):
        k = _uniform_in_degree(edge_index, len(h))
        if k and not torch.is_grad_enabled():
            x = _dense_gat(self.conv, h, edge_index, edge_weight, k)
        else:
            attr = None if edge_weight is None else edge_weight[:, None]
            x = self.conv(h, edge_index, edge_attr=attr)
        return h + torch.relu(self.norm(x))


def _uniform_in_degree(edge_index: torch.Tensor, n: int) -> int:
    """``k`` when every node receives exactly ``k`` edges, stored centre by centre and none from
    itself (the k-NN graph's layout), else 0."""
    e = edge_index.shape[1]
    if n == 0 or e % n or e == 0:
        return 0
    k = e // n
    centres = edge_index[1].view(n, k)
    same = (centres == torch.arange(n, device=centres.device)[:, None]).all()
    return k if same and not (edge_index[0] == edge_index[1]).any() else 0


def _dense_gat(conv: GATConv, x: torch.Tensor, edge_index: torch.Tensor,
               edge_weight: torch.Tensor | None, k: int) -> torch.Tensor:
    """``GATConv.forward`` (concat heads, self loops with the mean edge attribute, bias) for a
    graph of uniform in-degree ``k``: the per-node softmax over ``k + 1`` senders is a dense
    ``[M, k + 1, heads]`` tensor, ~5x faster than gather/scatter on the CPU. Inference only."""
    n, heads, ch = x.shape[0], conv.heads, conv.out_channels
    xs = conv.lin(x).view(n, heads, ch)
    a_src, a_dst = (xs * conv.att_src).sum(-1), (xs * conv.att_dst).sum(-1)  # [M, H]
    senders = torch.cat([edge_index[0].view(n, k),
                         torch.arange(n, device=x.device)[:, None]], 1)  # [M, k + 1]
    alpha = a_src[senders] + a_dst[:, None, :]
    if edge_weight is not None and conv.lin_edge is not None:
        attr = edge_weight.view(n, k)
        attr = torch.cat([attr, attr.mean(1, keepdim=True)], 1)  # self loop: fill_value "mean"
        # lin_edge is linear without bias on a 1-D attribute: its attention term is attr * w
        w = (conv.lin_edge.weight.view(heads, ch) * conv.att_edge.view(heads, ch)).sum(-1)
        alpha = alpha + attr[..., None] * w
    alpha = torch.softmax(torch.nn.functional.leaky_relu(alpha, conv.negative_slope), dim=1)
    out = (alpha[..., None] * xs[senders]).sum(1).reshape(n, heads * ch)
    return out if conv.bias is None else out + conv.bias


class GINBlock(nn.Module):
    """Residual GIN layer: ``h + MLP((1 + eps) h + sum_neighbours h)`` (sum aggregation)."""

    def __init__(self, hidden: int):
        super().__init__()
        self.conv = GINConv(mlp([hidden, hidden, hidden]), train_eps=True)
        self.norm = nn.LayerNorm(hidden)

    def forward(self, h, edge_index):
        return h + torch.relu(self.norm(self.conv(h, edge_index)))


class GlobalContext(nn.Module):
    """Cross-attention from ``T`` learned tokens to the nodes of each graph: ``[B, T, H]``.

    Each token is a softmax-weighted average of its graph's nodes (softmax over the nodes of one
    graph), so the context summarizes where the consistent motion is, whatever ``M`` is.
    """

    def __init__(self, hidden: int, tokens: int):
        super().__init__()
        self.queries = nn.Parameter(torch.randn(tokens, hidden) / hidden ** 0.5)
        self.key = nn.Linear(hidden, hidden)
        self.value = nn.Linear(hidden, hidden)

    def forward(self, h: torch.Tensor, batch: torch.Tensor, num_graphs: int) -> torch.Tensor:
        scores = self.key(h) @ self.queries.t() / h.shape[-1] ** 0.5  # [M, T]
        attn = softmax(scores, batch, num_nodes=num_graphs, dim=0)
        weighted = attn[:, :, None] * self.value(h)[:, None, :]  # [M, T, H]
        out = h.new_zeros(num_graphs, *weighted.shape[1:])
        return out.index_add_(0, batch, weighted)


class CrossAttention(nn.Module):
    """Nodes attend to their graph's context tokens; residual update of ``h [M, H]``."""

    def __init__(self, hidden: int):
        super().__init__()
        self.query = nn.Linear(hidden, hidden)
        self.key = nn.Linear(hidden, hidden)
        self.value = nn.Linear(hidden, hidden)
        self.norm = nn.LayerNorm(hidden)

    def forward(self, h: torch.Tensor, context: torch.Tensor, batch: torch.Tensor) -> torch.Tensor:
        ctx = context[batch]  # [M, T, H]
        scores = (self.key(ctx) @ self.query(h)[:, :, None])[..., 0] / h.shape[-1] ** 0.5
        mixed = (torch.softmax(scores, dim=-1)[:, :, None] * self.value(ctx)).sum(1)
        return h + torch.relu(self.norm(mixed))


class EdgeImportance(nn.Module):
    """Refined edge weights in ``(0, 1)`` from the context-aware features of both ends, times
    the graph's own ``edge_weight``: edges between mutually consistent nodes are kept."""

    def __init__(self, hidden: int):
        super().__init__()
        self.proj = nn.Linear(hidden, hidden)

    def forward(self, h, edge_index, edge_weight):
        z = self.proj(h)
        logit = (z[edge_index[0]] * z[edge_index[1]]).sum(-1) / h.shape[-1] ** 0.5
        w = torch.sigmoid(logit)
        return w if edge_weight is None else w * edge_weight
