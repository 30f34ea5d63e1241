"""Regressor checkpoints: weights with their :class:`~epigraph_vo.config.RegressorConfig`.

A plain dict (read with ``torch.load(weights_only=True)``): ``format_version``, ``family``
(``"regressor"``), ``architecture``, ``regressor`` (the config as a dict), ``state_dict``, and
what training adds (``train``, ``data``, ``metrics``, ``epoch``; a resumable one also
``optimizer``, ``best_val_loss``, ``rng``). Loading is strict about every weight.
"""
from __future__ import annotations

import dataclasses
import os

from epigraph_vo.errors import EpigraphError
from epigraph_vo.files import atomic_path
from epigraph_vo.network.checkpoint import load_dict

FORMAT_VERSION = 1
FAMILY = "regressor"
_REQUIRED = ("format_version", "family", "architecture", "regressor", "state_dict")


class RegressorCheckpointError(EpigraphError):
    """A regressor checkpoint that is missing, unreadable or of another format or model."""


def save_regressor(path: str | os.PathLike, model, regressor_cfg, **fields) -> None:
    """Write ``model``'s weights with its config and ``fields`` (plain types), atomically."""
    import torch

    ckpt = {"format_version": FORMAT_VERSION, "family": FAMILY,
            "architecture": regressor_cfg.architecture,
            "regressor": dataclasses.asdict(regressor_cfg), "state_dict": model.state_dict(), **fields}
    with atomic_path(path, overwrite=True) as tmp:  # a run rewrites last.pt each epoch
        torch.save(ckpt, tmp)


def read_regressor(path: str | os.PathLike) -> dict:
    """The checkpoint dict at ``path`` (on the CPU), checked for its keys and version."""
    ckpt = load_dict(path, RegressorCheckpointError, _REQUIRED, "a regressor checkpoint")
    if ckpt["family"] != FAMILY:
        raise RegressorCheckpointError(f"{path}: not a regressor checkpoint (family {ckpt['family']!r})")
    if ckpt["format_version"] != FORMAT_VERSION:
        raise RegressorCheckpointError(f"{path}: format version {ckpt['format_version']}, this "
                                       f"epigraph_vo reads version {FORMAT_VERSION}")
    return ckpt


def regressor_config_of(ckpt: dict, path: str | os.PathLike = "checkpoint"):
    from epigraph_vo.config import ConfigError, RegressorConfig, from_dict

    try:
        return from_dict(ckpt["regressor"], RegressorConfig())
    except ConfigError as exc:
        raise RegressorCheckpointError(f"{path}: {exc}") from None


def load_regressor(path: str | os.PathLike, device: str = "cpu"):
    """``(network in eval mode on device, RegressorConfig, checkpoint dict)``."""
    from epigraph_vo.regressors.models import build_regressor

    ckpt = read_regressor(path)
    cfg = regressor_config_of(ckpt, path)
    model = build_regressor(cfg)
    try:
        model.load_state_dict(ckpt["state_dict"], strict=True)
    except RuntimeError as exc:
        raise RegressorCheckpointError(f"{path}: weights do not fit a {cfg.architecture} of width "
                                       f"{cfg.width} ({str(exc).splitlines()[0]})") from None
    return model.to(device).eval(), cfg, ckpt
