"""Checkpoints: weights plus everything needed to rebuild and judge them, in plain types only.

A checkpoint is a dict of tensors and plain Python values (so ``torch.load(weights_only=True)``
can read it and a file from elsewhere cannot run code):

- ``format_version`` (int), ``architecture`` and ``head`` (str), ``network`` (the
  :class:`~epigraph_vo.config.NetworkConfig` as a dict), ``train`` (the training config as a
  dict), ``data`` (str: what it was trained on), ``metrics`` (validation figures), ``epoch``
  (epochs completed), ``state_dict``; a resumable one adds ``optimizer``, ``best_val_loss`` and ``rng``.

Loading is strict: the format version must match and ``load_state_dict(strict=True)``.
"""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from epigraph_vo.errors import EpigraphError
from epigraph_vo.files import atomic_path

FORMAT_VERSION = 1
_REQUIRED = ("format_version", "architecture", "head", "network", "state_dict")


class CheckpointError(EpigraphError):
    """A checkpoint that is missing, unreadable, of another format version or another model."""


def save_checkpoint(path: str | os.PathLike, model, network_cfg, **fields) -> None:
    """Write ``model``'s weights with its config and ``fields`` (plain types), atomically."""
    import torch

    model = getattr(model, "module", model)  # unwrap DistributedDataParallel
    ckpt = {"format_version": FORMAT_VERSION, "architecture": network_cfg.architecture,
            "head": network_cfg.head, "network": dataclasses.asdict(network_cfg),
            "state_dict": model.state_dict(), **fields}
    with atomic_path(path, overwrite=True) as tmp:  # a run rewrites last.pt each epoch
        torch.save(ckpt, tmp)


def load_dict(path: str | os.PathLike, error: type[EpigraphError], required: tuple[str, ...],
              what: str) -> dict:
    """The dict saved at ``path`` (on the CPU, weights only), holding every ``required`` key.

    Any failure is one ``error`` naming the file: missing, unreadable, or not ``what``.
    """
    import pickle

    import torch

    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: no such checkpoint")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except (RuntimeError, OSError, EOFError, pickle.UnpicklingError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise error(f"{path}: not a loadable checkpoint ({first})") from None
    missing = [k for k in required if not isinstance(ckpt, dict) or k not in ckpt]
    if missing:
        raise error(f"{path}: not {what} (missing {', '.join(missing)})")
    return ckpt


def read_checkpoint(path: str | os.PathLike) -> dict:
    """The checkpoint dict at ``path`` (on the CPU), checked for its keys and format version."""
    ckpt = load_dict(path, CheckpointError, _REQUIRED, "an epigraph_vo checkpoint")
    if ckpt["format_version"] != FORMAT_VERSION:
        raise CheckpointError(f"{path}: checkpoint format version {ckpt['format_version']}, "
                              f"this epigraph_vo reads version {FORMAT_VERSION}")
    return ckpt


def network_config_of(ckpt: dict, path: str | os.PathLike = "checkpoint"):
    """The :class:`NetworkConfig` stored in a checkpoint (unknown keys are an error)."""
    from epigraph_vo.config import ConfigError, NetworkConfig, from_dict

    try:
        return from_dict(ckpt["network"], NetworkConfig())
    except ConfigError as exc:
        raise CheckpointError(f"{path}: {exc}") from None


def load_network(path: str | os.PathLike, device: str = "cpu"):
    """``(PoseNetwork in eval mode on device, checkpoint dict)``; strict about every weight."""
    from epigraph_vo.network.model import build_network

    ckpt = read_checkpoint(path)
    model = build_network(network_config_of(ckpt, path))
    try:
        model.load_state_dict(ckpt["state_dict"], strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"{path}: weights do not fit the {ckpt['architecture']}/"
                              f"{ckpt['head']} network ({str(exc).splitlines()[0]})") from None
    return model.to(device).eval(), ckpt
