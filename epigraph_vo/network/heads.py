"""The two pose heads on top of a backbone.

- :class:`RegressionHead` (the paper's): pooled graph feature -> MLP1 -> MLP2_1 (translation
  ``t``, 3) and MLP2_2 (quaternion ``q``, 4, normalized); ``E = [t / |t|]x R(q)``.
- :class:`NullspaceHead` (beyond the paper): per-node inlier logits -> weights -> differentiable
  weighted eight-point (:func:`epigraph_vo.geometry.torch_ops.weighted_eight_point`), then a few
  Ranftl & Koltun re-weighting passes that feed the Sampson residual of each node under the
  current ``E`` back in. It gives ``E`` (so ``R`` and the direction of ``t``); the translation's
  magnitude still comes from the regression head.

Conventions (``CONVENTIONS.md``): ``X_2 = R X_1 + t``, ``E = [t]x R``, ``x2^T E x1 = 0`` on the
normalized points ``x1 = x[:, 0:3]``, ``x2 = x[:, 3:6]``; quaternions ``(w, x, y, z)``.
"""
from __future__ import annotations

import torch
from torch import nn
from torch_geometric.utils import to_dense_batch

from epigraph_vo.geometry import torch_ops
from epigraph_vo.network.layers import mlp


class RegressionHead(nn.Module):
    """``g [B, H] -> q [B, 4]`` (unit, ``w >= 0``), ``t [B, 3]`` (metric), ``E [B, 3, 3]``."""

    def __init__(self, hidden: int):
        super().__init__()
        self.mlp1 = mlp([hidden, hidden, hidden], last_activation=True)
        self.mlp2_1 = mlp([hidden, hidden // 2, 3])
        self.mlp2_2 = mlp([hidden, hidden // 2, 4])
        with torch.no_grad():  # start at the identity rotation: consecutive frames barely rotate
            self.mlp2_2[-1].bias.copy_(torch.tensor([1.0, 0.0, 0.0, 0.0]))

    def forward(self, g: torch.Tensor) -> dict:
        z = self.mlp1(g)
        t = self.mlp2_1(z)
        q = torch_ops.canonical_quat(self.mlp2_2(z))
        t_dir = t / t.norm(dim=-1, keepdim=True).clamp_min(1e-9)
        E = torch_ops.essential_from_Rt(torch_ops.quat_to_rot(q), t_dir)
        return {"q": q, "t": t, "E": E}


def _residual_feature(E: torch.Tensor, x1: torch.Tensor, x2: torch.Tensor) -> torch.Tensor:
    """log10 of the Sampson distance ``[B, N]``, centred near tau = 1e-4 and scaled to ~unit range."""
    d = torch_ops.sampson_distance(E, x1, x2)
    return (torch.log10(d + 1e-12) + 4.0) / 3.0


def _dense(values: torch.Tensor, batch: torch.Tensor, num_graphs: int):
    """``to_dense_batch`` (``[B, N_max, ...]`` and mask ``[B, N_max]``); one graph is a view."""
    if num_graphs == 1:
        return values[None], torch.ones(1, len(values), dtype=torch.bool, device=values.device)
    return to_dense_batch(values, batch, batch_size=num_graphs)


class NullspaceHead(nn.Module):
    """Per-node inlier weights and the essential matrix they imply.

    ``forward(h [M, H], g [B, H], x [M, F], batch [M], E_coarse [B, 3, 3]) -> {"E_iters":
    [B, 3, 3] per pass, "logit_iters": [M] per pass}``: pass 0 weighs from the graph features and
    the Sampson residual under ``E_coarse`` (the regression head's); each of the ``iterations``
    following passes adds a residual update from ``(h, Sampson residual, logit)``.
    Every ``E`` has ``|E|_F = sqrt(2)`` and an arbitrary sign, and is not projected onto the
    essential manifold (see ``weighted_eight_point``). Eight-point runs in float64.
    """

    def __init__(self, hidden: int, iterations: int):
        super().__init__()
        self.initial = mlp([2 * hidden + 1, hidden, 1])
        self.reweight = nn.ModuleList([mlp([hidden + 2, hidden, 1]) for _ in range(iterations)])

    def forward(self, h, g, x, batch, E_coarse) -> dict:
        x1, mask = _dense(x[:, 0:3].double(), batch, len(g))
        x2, _ = _dense(x[:, 3:6].double(), batch, len(g))
        # pass 0 also sees each node's residual under the regression head's coarse E
        r = _residual_feature(E_coarse.detach().double(), x1, x2)[mask].to(h.dtype)
        logit = self.initial(torch.cat([h, g[batch], r[:, None]], dim=-1))[:, 0]
        E = self._solve(logit, batch, mask, x1, x2)
        E_iters, logit_iters = [E.float()], [logit]
        for step in self.reweight:
            # residuals are detached: each pass is supervised on its own, as in Ranftl & Koltun
            r = _residual_feature(E.detach(), x1, x2)[mask].to(h.dtype)
            logit = logit + step(torch.cat([h, r[:, None], logit[:, None]], dim=-1))[:, 0]
            E = self._solve(logit, batch, mask, x1, x2)
            E_iters.append(E.float())
            logit_iters.append(logit)
        return {"E_iters": E_iters, "logit_iters": logit_iters}

    @staticmethod
    def _solve(logit, batch, mask, x1, x2) -> torch.Tensor:
        w, _ = _dense(torch.sigmoid(logit).double(), batch, len(x1))
        return torch_ops.weighted_eight_point(x1, x2, w * mask)
