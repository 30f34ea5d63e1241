"""``PoseNetwork``: a backbone from the registry plus the pose heads, and its factory."""
from __future__ import annotations

import torch
from torch import nn

from epigraph_vo.network.architectures import make_backbone
from epigraph_vo.network.heads import NullspaceHead, RegressionHead

HEADS = ("regression", "nullspace")
INPUTS = ("coordinates", "residuals", "fit")
# the graph's node features each kind of inputs reads (graph.node_features)
NODE_FEATURES_OF = {"coordinates": "coordinates", "residuals": "residuals", "fit": "residuals"}


class PoseNetwork(nn.Module):
    """Relative pose from a batch of epipolar graphs.

    ``head="regression"`` is the paper's network; ``head="nullspace"`` adds the per-node weights
    and weighted eight-point solve (its regression head still gives the translation magnitude,
    and its regression outputs remain available for comparison).
    """

    def __init__(self, architecture: str, head: str, in_features: int = 6, hidden: int = 64,
                 gat_heads: int = 4, context_tokens: int = 8, reweight_iterations: int = 3,
                 inputs: str = "coordinates"):
        super().__init__()
        if head not in HEADS:
            raise ValueError(f"unknown head '{head}' (known: {', '.join(HEADS)})")
        if inputs not in INPUTS:
            raise ValueError(f"unknown network inputs '{inputs}' (known: {', '.join(INPUTS)})")
        if in_features < (6 if inputs == "coordinates" else 7):
            raise ValueError(f"in_features must be >= 6 ([x1_hat; x2_hat]) and hold features "
                             f"beyond them for inputs '{inputs}', got {in_features}")
        self.architecture, self.head, self.in_features = architecture, head, in_features
        self.inputs = inputs
        self.backbone = make_backbone(architecture, in_features, hidden, gat_heads, context_tokens,
                                      inputs)
        self.regression = RegressionHead(hidden)
        self.nullspace = NullspaceHead(hidden, reweight_iterations) if head == "nullspace" else None

    def forward(self, data, nullspace: bool = True) -> dict:
        """Run on a PyG ``Data``/``Batch`` of ``B`` graphs with ``M`` nodes in all
        (``nullspace=False`` skips that head, for inference with the regression head alone).

        Inputs (attributes of ``data``):
          x: ``[M, F]`` float, ``F = in_features``; ``x[:, 0:3]`` is ``x1_hat = K0^-1 [u0, v0, 1]``,
             ``x[:, 3:6]`` is ``x2_hat`` (normalized homogeneous), further columns are extras.
          edge_index: ``[2, E]`` long (k-NN in image 1); edge_weight: ``[E]`` float or absent.
          batch: ``[M]`` long graph id of each node (absent for a single graph).
          E0: ``[B, 3, 3]`` the graphs' initial essential matrices (``inputs`` other than coordinates: they
          seed the nullspace head's first pass instead of the regression head's ``E``).
        Outputs:
          q: ``[B, 4]`` unit quaternion ``(w, x, y, z)``, ``w >= 0``, of ``R`` (``X_2 = R X_1 + t``).
          t: ``[B, 3]`` translation in metres (its norm is the predicted magnitude).
          E: ``[B, 3, 3]`` ``[t/|t|]x R`` from the regression head, ``|E|_F = sqrt(2)``.
          nullspace head only: E_iters (list of ``[B, 3, 3]``, last is the answer, arbitrary sign,
          ``|E|_F = sqrt(2)``), logit_iters (list of ``[M]`` inlier logits), weights ``[M]`` in (0, 1).
        """
        x = data.x
        if x.dim() != 2 or x.shape[1] != self.in_features:
            raise ValueError(f"data.x must be [M, {self.in_features}], got {list(x.shape)}")
        batch = data.batch if getattr(data, "batch", None) is not None else \
            torch.zeros(len(x), dtype=torch.long, device=x.device)
        num_graphs = int(getattr(data, "num_graphs", 1) or 1)
        edge_weight = getattr(data, "edge_weight", None)
        h, g = self.backbone(x, data.edge_index, edge_weight, batch, num_graphs)
        out = self.regression(g)
        if self.nullspace is not None and nullspace:
            coarse = out["E"] if self.inputs == "coordinates" else data.E0.to(out["E"].dtype)
            out.update(self.nullspace(h, g, x, batch, coarse))
            out["weights"] = torch.sigmoid(out["logit_iters"][-1])
        return out


def build_network(cfg) -> PoseNetwork:
    """The network described by a :class:`epigraph_vo.config.NetworkConfig`."""
    return PoseNetwork(architecture=cfg.architecture, head=cfg.head, in_features=cfg.in_features,
                       hidden=cfg.hidden, gat_heads=cfg.gat_heads,
                       context_tokens=cfg.context_tokens,
                       reweight_iterations=cfg.reweight_iterations, inputs=cfg.inputs)
