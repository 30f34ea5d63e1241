"""Torch twins of the geometry core, batched and differentiable, for the network and its loss.

Shapes carry a leading batch dimension ``B``. Gradients through ``eigh`` are guarded: the
eigenvector derivative contains ``1 / (lambda_i - lambda_j)``, which explodes when eigenvalues
are close, so the weighted eight-point adds a tiny ridge and clamps those gaps (Ranftl & Koltun).
"""
from __future__ import annotations

import torch


def quat_to_rot(q: torch.Tensor) -> torch.Tensor:
    """``[B, 4]`` ``(w, x, y, z)`` (normalized here) -> ``[B, 3, 3]``."""
    q = q / q.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    w, x, y, z = q.unbind(-1)
    R = torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], dim=-1)
    return R.reshape(q.shape[:-1] + (3, 3))


def canonical_quat(q: torch.Tensor) -> torch.Tensor:
    """Unit norm and ``w >= 0`` (``w == 0`` keeps its sign; it is measure-zero in training)."""
    q = q / q.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    return torch.where(q[..., :1] < 0, -q, q)


def skew(v: torch.Tensor) -> torch.Tensor:
    """``[B, 3]`` -> ``[B, 3, 3]`` with ``skew(a) @ b == cross(a, b)``."""
    x, y, z = v.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack([o, -z, y, z, o, -x, -y, x, o], dim=-1).reshape(v.shape[:-1] + (3, 3))


def essential_from_Rt(R: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """``E = [t]x R``, ``[B, 3, 3]``."""
    return skew(t) @ R


def sampson_distance(E: torch.Tensor, x1: torch.Tensor, x2: torch.Tensor) -> torch.Tensor:
    """``E [B, 3, 3]`` (or ``[3, 3]``), ``x1, x2 [B, N, 3]`` (or ``[N, 3]``) -> ``[B, N]``."""
    Ex1 = x1 @ E.transpose(-1, -2)
    Etx2 = x2 @ E
    num = (x2 * Ex1).sum(-1) ** 2
    den = Ex1[..., 0] ** 2 + Ex1[..., 1] ** 2 + Etx2[..., 0] ** 2 + Etx2[..., 1] ** 2
    return num / den.clamp_min(1e-30)


def hartley_normalization(x: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """Weighted Hartley similarity ``[B, 3, 3]`` for ``x [B, N, 3]``, ``w [B, N]``."""
    wsum = w.sum(-1, keepdim=True).clamp_min(1e-12)
    c = (w[..., None] * x[..., :2]).sum(-2) / wsum
    d = (w * (x[..., :2] - c[:, None]).norm(dim=-1)).sum(-1, keepdim=True) / wsum
    s = (2.0 ** 0.5) / d.clamp_min(1e-12)
    T = torch.zeros(x.shape[0], 3, 3, dtype=x.dtype, device=x.device)
    T[:, 0, 0] = s[:, 0]
    T[:, 1, 1] = s[:, 0]
    T[:, 0, 2] = -s[:, 0] * c[:, 0]
    T[:, 1, 2] = -s[:, 0] * c[:, 1]
    T[:, 2, 2] = 1.0
    return T


class _GuardedEigh(torch.autograd.Function):
    """``eigh`` whose backward clamps ``1 / (lambda_i - lambda_j)`` at ``1 / eps``."""

    eps = 1e-9

    @staticmethod
    def forward(ctx, M):
        vals, vecs = torch.linalg.eigh(M)
        ctx.save_for_backward(vals, vecs)
        return vals, vecs

    @staticmethod
    def backward(ctx, gvals, gvecs):
        vals, vecs = ctx.saved_tensors
        diff = vals[..., None, :] - vals[..., :, None]  # F_ij = lambda_j - lambda_i
        eps = _GuardedEigh.eps
        safe = torch.where(diff.abs() < eps, torch.full_like(diff, eps) * torch.sign(diff + 1e-30), diff)
        F = 1.0 / safe
        F.diagonal(dim1=-2, dim2=-1).zero_()
        Vt = vecs.transpose(-1, -2)
        inner = torch.zeros_like(vecs)
        if gvecs is not None:
            inner = inner + F * (Vt @ gvecs)
        if gvals is not None:
            inner = inner + torch.diag_embed(gvals)
        g = vecs @ inner @ Vt
        return 0.5 * (g + g.transpose(-1, -2))


def weighted_eight_point(x1: torch.Tensor, x2: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """Differentiable weighted eight-point: ``x1, x2 [B, N, 3]``, ``w [B, N]`` -> ``E [B, 3, 3]``.

    The nullspace of the Hartley-normalized ``A^T W A`` (the paper's "message passing
    approximates the nullspace of A", made explicit), denormalized and scaled to
    ``|E|_F = sqrt(2)`` (the norm of an essential matrix with singular values ``(1, 1, 0)``).
    The sign is arbitrary, as for any nullspace vector: losses must compare up to sign.

    It is deliberately *not* projected onto the essential manifold here: an SVD backward
    contains ``1 / (s_i^2 - s_j^2)``, which diverges exactly at an essential matrix where
    ``s_1 = s_2``. The loss's singular-value term pulls the spectrum to ``(1, 1, 0)`` instead,
    and :func:`project_to_essential` (no gradient) is applied before decomposition.
    """
    w = w / w.sum(-1, keepdim=True).clamp_min(1e-12)
    T1, T2 = hartley_normalization(x1, w), hartley_normalization(x2, w)
    y1, y2 = x1 @ T1.transpose(-1, -2), x2 @ T2.transpose(-1, -2)
    A = (y2[..., :, None] * y1[..., None, :]).reshape(x1.shape[0], -1, 9)
    M = (A * w[..., None]).transpose(-1, -2) @ A
    M = M + 1e-10 * torch.eye(9, dtype=M.dtype, device=M.device)
    _, vecs = _GuardedEigh.apply(M)
    En = vecs[..., 0].reshape(-1, 3, 3)
    E = T2.transpose(-1, -2) @ En @ T1
    return E * (2.0 ** 0.5) / E.flatten(1).norm(dim=-1).clamp_min(1e-12)[:, None, None]


@torch.no_grad()
def project_to_essential(E: torch.Tensor) -> torch.Tensor:
    """Singular values set to ``(1, 1, 0)``, ``[B, 3, 3]``; no gradient (see above)."""
    U, _, Vh = torch.linalg.svd(E)
    S = torch.tensor([1.0, 1.0, 0.0], dtype=E.dtype, device=E.device)
    return U @ torch.diag_embed(S.expand(E.shape[0], 3)) @ Vh
