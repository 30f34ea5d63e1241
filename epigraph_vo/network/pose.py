"""From network outputs to relative poses, for each head (used by the solver and validation).

Poses follow ``CONVENTIONS.md``: ``X_2 = R X_1 + t`` with ``|t| = 1``, and a metric ``scale``
(the norm of the regression head's ``t``).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch

from epigraph_vo.geometry import project_to_essential, quat_to_rot, recover_relative_pose

MIN_SUPPORT = 8  # the eight-point minimum: fewer confident nodes fall back to the top-8


class HeadPose(NamedTuple):
    """One graph's pose from one head: ``R [3, 3]``, ``t [3]`` unit, ``scale`` metres,
    ``support [M_b]`` bool over the graph's nodes (the nodes the pose rests on)."""

    R: np.ndarray
    t: np.ndarray
    scale: float
    support: np.ndarray


def _graph_slices(batch: torch.Tensor, num_graphs: int) -> list[slice]:
    counts = torch.bincount(batch, minlength=num_graphs).tolist()
    ends = np.cumsum(counts)
    return [slice(int(e - c), int(e)) for c, e in zip(counts, ends)]


def regression_poses(out: dict, batch: torch.Tensor, num_graphs: int) -> list[HeadPose]:
    """The paper's head: ``R = R(q)``, ``t`` as regressed (normalized), every node as support."""
    q = out["q"].detach().double().cpu().numpy()
    t = out["t"].detach().double().cpu().numpy()
    poses = []
    for b, sl in enumerate(_graph_slices(batch, num_graphs)):
        scale = float(np.linalg.norm(t[b]))
        t_dir = t[b] / scale if scale > 0 else np.array([0.0, 0.0, 1.0])
        poses.append(HeadPose(quat_to_rot(q[b]), t_dir, scale, np.ones(sl.stop - sl.start, bool)))
    return poses


def nullspace_poses(out: dict, x: torch.Tensor, batch: torch.Tensor,
                    num_graphs: int) -> list[HeadPose]:
    """The nullspace head: its last ``E`` projected onto the essential manifold, decomposed with
    cheirality over the nodes of weight > 0.5; the magnitude from the regression head."""
    E = out["E_iters"][-1].detach().double().cpu().numpy()
    w = out["weights"].detach().cpu().numpy()
    xs = x.detach().double().cpu().numpy()
    scales = out["t"].detach().double().norm(dim=-1).cpu().numpy()
    poses = []
    for b, sl in enumerate(_graph_slices(batch, num_graphs)):
        support = _support(w[sl])
        R, t, _ = recover_relative_pose(project_to_essential(E[b]), xs[sl, 0:3], xs[sl, 3:6],
                                        mask=support)
        poses.append(HeadPose(R, t, float(scales[b]), support))
    return poses


def _support(w: np.ndarray) -> np.ndarray:
    support = w > 0.5
    if support.sum() < MIN_SUPPORT:
        support = np.zeros(len(w), bool)
        support[np.argsort(-w)[:MIN_SUPPORT]] = True
    return support


def head_poses(out: dict, data, head: str) -> list[HeadPose]:
    """Poses of ``head`` (``"regression"`` or ``"nullspace"``) for every graph of ``data``."""
    batch = data.batch if getattr(data, "batch", None) is not None else \
        torch.zeros(len(data.x), dtype=torch.long, device=data.x.device)
    num_graphs = int(getattr(data, "num_graphs", 1) or 1)
    if head == "nullspace":
        return nullspace_poses(out, data.x, batch, num_graphs)
    return regression_poses(out, batch, num_graphs)
