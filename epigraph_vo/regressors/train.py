"""Training a regressor on image pairs: ``epigraph-vo train`` with ``family: regressor``.

The same files as the graph network's training (``best.pt``, ``last.pt``, ``train_log.csv``,
``train.yaml``), written atomically after every epoch, so Ctrl-C leaves the last complete epoch
and ``--resume`` continues it. One process (the pairs are small; no DDP).
"""
from __future__ import annotations

import dataclasses
import logging
import math
import os
import time
from pathlib import Path

import numpy as np
import torch

from epigraph_vo.network.run_folder import TrainError, check_run_folder, read_log, restore, write_log
from epigraph_vo.network.train import SUCCESS_DEG, resolve_device
from epigraph_vo.regressors import FLOW_INPUT
from epigraph_vo.regressors.checkpoint import read_regressor, save_regressor
from epigraph_vo.regressors.loss import RegressorLoss
from epigraph_vo.regressors.models import build_regressor

log = logging.getLogger(__name__)


def pose_errors(out: dict, q_gt: torch.Tensor, t_gt: torch.Tensor) -> list[float]:
    """max(DRE, DTE) in degrees of each pair of a batch (DTE on the direction of ``t``)."""
    from epigraph_vo.evaluation.metrics import dre_deg, dte_deg
    from epigraph_vo.geometry import quat_to_rot

    errors = []
    for q, t, qg, tg in zip(out["q"].double().numpy(), out["t"].double().numpy(),
                            q_gt.double().numpy(), t_gt.double().numpy()):
        err = max(float(dre_deg(quat_to_rot(qg), quat_to_rot(q))), float(dte_deg(tg, t)))
        errors.append(err if math.isfinite(err) else 180.0)
    return errors


def _epoch(model, loss_fn, loader, optimizer=None, grad_clip: float = 0.0, desc: str = ""):
    """One pass; trains when ``optimizer`` is given. ``(mean loss, [max(DRE, DTE)] or [])``."""
    from tqdm import tqdm

    model.train(optimizer is not None)
    total, count, errors = 0.0, 0, []
    with torch.set_grad_enabled(optimizer is not None):
        for x, q, t in tqdm(loader, desc=desc, unit="batch", leave=False, disable=not desc):
            out = model(x)
            loss, _ = loss_fn(out, q, t)
            if optimizer is not None:
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if grad_clip > 0:
                    torch.nn.utils.clip_grad_norm_(model.parameters(), grad_clip)
                optimizer.step()
            else:
                errors += pose_errors(out, q, t)
            total, count = total + loss.item() * len(x), count + len(x)
    return total / max(count, 1), errors


def train_regressor(cfg, out: str | os.PathLike, resume: bool = False, force: bool = False) -> dict:
    """Train ``cfg.regressor`` on ``cfg.images`` into ``out``; the best epoch's metrics."""
    from epigraph_vo.config import render_section
    from epigraph_vo.files import atomic_write_text
    from epigraph_vo.regressors.dataset import training_sets

    out = Path(out)
    check_run_folder(out, resume, force)
    if int(os.environ.get("WORLD_SIZE", "1")) > 1:
        raise TrainError("regressors train in one process (no torchrun)")
    device = resolve_device(cfg.device)
    if device.type != "cpu":
        raise TrainError(f"regressors train on the CPU here; train.device is '{cfg.device}'")
    torch.manual_seed(cfg.seed)
    if cfg.num_threads > 0:
        torch.set_num_threads(cfg.num_threads)
    r = cfg.regressor
    train_set, val_set, description = training_sets(cfg.images, tuple(r.input_size), cfg.data.val_fraction,
                                                    r.architecture in FLOW_INPUT, cfg.images.max_pairs)
    loader = torch.utils.data.DataLoader(train_set, batch_size=cfg.batch_size, shuffle=True,
                                         generator=torch.Generator().manual_seed(cfg.seed))
    val_loader = torch.utils.data.DataLoader(val_set, batch_size=cfg.batch_size)
    model = build_regressor(r)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    start, best = _resume(out, model, optimizer) if resume else (0, math.inf)
    loss_fn = RegressorLoss(r.architecture, r.beta, r.magnitude_weight)
    rows = read_log(out) if resume else []
    atomic_write_text(out / "train.yaml", render_section(cfg), overwrite=True)  # check_run_folder
    log.info("training %s (%d weights): %s", r.architecture,
             sum(p.numel() for p in model.parameters()), description)
    best_row: dict = {}
    for epoch in range(start, cfg.epochs):
        tic = time.perf_counter()
        train_loss, _ = _epoch(model, loss_fn, loader, optimizer, cfg.grad_clip,
                               desc=f"epoch {epoch + 1}/{cfg.epochs}")
        val_loss, errors = _epoch(model, loss_fn, val_loader)
        row = {"epoch": epoch + 1, "train_loss": train_loss, "val_loss": val_loss,
               "val_median_err_deg": float(np.median(errors)),
               "val_success": float(np.mean(np.array(errors) < SUCCESS_DEG)),
               "seconds": round(time.perf_counter() - tic, 2)}
        rows.append(row)
        improved = val_loss < best
        best = min(best, val_loss)
        fields = dict(train=dataclasses.asdict(cfg), data=description, epoch=epoch + 1,
                      metrics={k: float(v) for k, v in row.items()})
        if improved:
            best_row = row
            save_regressor(out / "best.pt", model, r, **fields)
        save_regressor(out / "last.pt", model, r, **fields, optimizer=optimizer.state_dict(),
                       best_val_loss=float(best), rng=torch.get_rng_state())
        write_log(out, rows)
        log.info("epoch %d: %s", epoch + 1, ", ".join(f"{k} {v:.4g}" for k, v in row.items() if k != "epoch"))
    return best_row or (min(rows, key=lambda row: float(row["val_loss"])) if rows else {})


def _resume(out: Path, model, optimizer) -> tuple[int, float]:
    ckpt = read_regressor(out / "last.pt")
    return restore(ckpt, out, model, optimizer, "regressor", ckpt["architecture"])
