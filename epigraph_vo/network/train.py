"""Training the relational pose network: one process, or several under ``torchrun`` (DDP).

:func:`train` reads as its steps: set up the process group and device, build the pair graphs and
the 80/20 split, build the network and Adam, resume if asked, then per epoch train, validate,
log one CSV row and write ``last.pt`` (resumable) and ``best.pt`` (lowest validation loss).
Only rank 0 writes; every file is written atomically, so Ctrl-C leaves the last complete epoch.

Output folder: ``best.pt``, ``last.pt``, ``train_log.csv``, ``train.yaml`` (the config used).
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

from epigraph_vo.files import atomic_write_text
from epigraph_vo.network.checkpoint import read_checkpoint, save_checkpoint
from epigraph_vo.network.loss import PoseLoss
from epigraph_vo.network.model import build_network
from epigraph_vo.network.pose import head_poses
from epigraph_vo.network.run_folder import TrainError, check_run_folder, read_log, restore, write_log

log = logging.getLogger(__name__)
SUCCESS_DEG = 5.0  # a pair is a success when max(DRE, DTE) is below this


@dataclasses.dataclass
class Context:
    """Where this process runs: its rank among ``world`` processes, and its device."""

    rank: int = 0
    world: int = 1
    device: torch.device = torch.device("cpu")

    @property
    def main(self) -> bool:
        return self.rank == 0


def resolve_device(name: str, local_rank: int = 0) -> torch.device:
    """``auto`` -> ``cuda:LOCAL_RANK`` where CUDA is available, else the CPU."""
    if name == "auto":
        name = f"cuda:{local_rank}" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise TrainError(f"train.device is '{name}' but CUDA is not available")
    return torch.device(name)


def setup_context(device: str) -> Context:
    """Join the process group when started by torchrun (``WORLD_SIZE > 1``): gloo on the CPU."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    dev = resolve_device(device, local_rank)
    if world > 1 and not torch.distributed.is_initialized():
        if dev.type == "cuda":
            torch.cuda.set_device(dev)
        torch.distributed.init_process_group("nccl" if dev.type == "cuda" else "gloo")
    rank = torch.distributed.get_rank() if world > 1 else 0
    return Context(rank=rank, world=world, device=dev)


# ---------------------------------------------------------------------------------------------
# Data


def make_loaders(cfg, ctx: Context):
    """Train and validation loaders over the pair graphs; training is sharded under DDP."""
    from torch.utils.data.distributed import DistributedSampler
    from torch_geometric.loader import DataLoader

    from epigraph_vo.network.dataset import GraphDataset, split, stored_graphs, training_pairs

    pairs, description = training_pairs(cfg.data)
    if len(pairs) < 2:
        raise TrainError(f"need at least 2 training pairs, got {len(pairs)} ({description})")
    graphs = stored_graphs(pairs, cfg.graph, cfg.data, cfg.data.graph_cache, ctx.main) \
        if cfg.data.graph_cache else GraphDataset(pairs, cfg.graph, cfg.data.inlier_tau)
    train_set, val_set = split(graphs, cfg.data.val_fraction, cfg.seed)
    sampler = DistributedSampler(train_set, num_replicas=ctx.world, rank=ctx.rank, shuffle=True,
                                 seed=cfg.seed) if ctx.world > 1 else None
    train = DataLoader(train_set, batch_size=cfg.batch_size, shuffle=sampler is None,
                       sampler=sampler, generator=torch.Generator().manual_seed(cfg.seed))
    # every rank validates on the whole split: exact figures, no padded duplicates to merge
    val = DataLoader(val_set, batch_size=cfg.batch_size, shuffle=False)
    return train, val, f"{description}; split {len(train_set)} train / {len(val_set)} validation"


# ---------------------------------------------------------------------------------------------
# Steps


def make_loss(cfg) -> PoseLoss:
    return PoseLoss(cfg.lambda_pose, cfg.lambda_F, cfg.lambda_svd, cfg.lambda_yaw, cfg.lambda_inlier,
                    cfg.scale_loss)


def _step_loss(model, loss_fn, batch):
    out = model(batch)
    return loss_fn(out, batch.q_gt, batch.t_gt, batch.inlier, batch.batch), out


def train_epoch(model, loss_fn, optimizer, loader, ctx: Context, grad_clip: float,
                desc: str) -> float:
    """One pass over ``loader``; returns the mean training loss of this process."""
    from tqdm import tqdm

    model.train()
    total, count = 0.0, 0
    bar = tqdm(loader, desc=desc, unit="batch", disable=not ctx.main, leave=False)
    for batch in bar:
        batch = batch.to(ctx.device)
        (loss, terms), _ = _step_loss(model, loss_fn, batch)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(model.parameters(), grad_clip)
        optimizer.step()
        total, count = total + terms["total"], count + 1
        bar.set_postfix(loss=f"{total / count:.4f}")
    return total / max(count, 1)


def _pose_errors(out, batch, head: str) -> list[float]:
    """max(DRE, DTE) in degrees of each graph of ``batch`` under ``head``."""
    from epigraph_vo.evaluation.metrics import dre_deg, dte_deg
    from epigraph_vo.geometry import quat_to_rot

    q_gt = batch.q_gt.double().cpu().numpy()
    t_gt = batch.t_gt.double().cpu().numpy()
    errors = []
    for b, pose in enumerate(head_poses(out, batch, head)):
        err = max(float(dre_deg(quat_to_rot(q_gt[b]), pose.R)), float(dte_deg(t_gt[b], pose.t)))
        errors.append(err if math.isfinite(err) else 180.0)
    return errors


@torch.no_grad()
def validate(model, loss_fn, loader, device, heads: tuple[str, ...]) -> dict:
    """Mean validation loss and, per head, the median max(DRE, DTE) and the success rate.

    ``model`` is the plain module (not the DDP wrapper): validation needs no synchronization.
    """
    model.eval()
    losses, errors = [], {h: [] for h in heads}
    for batch in loader:
        batch = batch.to(device)
        (loss, _), out = _step_loss(model, loss_fn, batch)
        losses.append((float(loss) * batch.num_graphs, batch.num_graphs))
        for h in heads:
            errors[h] += _pose_errors(out, batch, h)
    metrics = {"val_loss": sum(s for s, _ in losses) / max(sum(n for _, n in losses), 1)}
    for h, errs in errors.items():
        metrics[f"val_median_err_deg_{h}"] = float(np.median(errs)) if errs else float("nan")
        metrics[f"val_success_{h}"] = float(np.mean(np.array(errs) < SUCCESS_DEG)) if errs else 0.0
    return metrics


# ---------------------------------------------------------------------------------------------
# Files


def _resume_state(out: Path, model, optimizer) -> tuple[int, float]:
    """Load ``last.pt`` into model and optimizer: ``(next epoch, best validation loss)``."""
    ckpt = read_checkpoint(out / "last.pt")
    return restore(ckpt, out, model, optimizer, "network", f"{ckpt['architecture']}/{ckpt['head']}")


def _init_weights(model, path: str) -> None:
    """Start from the weights of checkpoint ``path`` (fine-tuning); the network must match."""
    ckpt = read_checkpoint(path)
    try:
        model.load_state_dict(ckpt["state_dict"], strict=True)
    except RuntimeError:
        raise TrainError(f"{path}: init weights are a {ckpt['architecture']}/{ckpt['head']} "
                         f"network of other settings than this run's network section") from None
    log.info("starting from the weights of %s (epoch %s)", path, ckpt.get("epoch"))


# ---------------------------------------------------------------------------------------------
# The loop


def train(cfg, out: str | os.PathLike, resume: bool = False, force: bool = False) -> dict:
    """Train per ``cfg`` (:class:`~epigraph_vo.config.TrainConfig`) into folder ``out``.

    An ``out`` holding an earlier run's files (:data:`~epigraph_vo.network.run_folder.RUN_FILES`) is continued with ``resume``
    or started over with ``force`` (each file replaced when the new run writes it); other files
    in ``out`` are never touched. Returns the validation metrics of the best epoch (on every rank).
    """
    if cfg.family == "regressor":
        from epigraph_vo.regressors.train import train_regressor
        return train_regressor(cfg, out, resume, force)
    out = Path(out)
    check_run_folder(out, resume, force)
    ctx = setup_context(cfg.device)
    try:
        return _run(cfg, out, resume, ctx)
    finally:
        if ctx.world > 1 and torch.distributed.is_initialized():
            torch.distributed.destroy_process_group()


def _run(cfg, out: Path, resume: bool, ctx: Context) -> dict:
    from epigraph_vo.config import render_section

    torch.manual_seed(cfg.seed)
    if cfg.num_threads > 0:
        torch.set_num_threads(cfg.num_threads)
    train_loader, val_loader, description = make_loaders(cfg, ctx)
    model = build_network(cfg.network).to(ctx.device)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    if cfg.init and not resume:
        _init_weights(model, cfg.init)
    start, best = _resume_state(out, model, optimizer) if resume else (0, math.inf)
    net = _wrap_ddp(model, ctx)
    loss_fn = make_loss(cfg)
    heads = ("regression", "nullspace") if cfg.network.head == "nullspace" else ("regression",)
    rows = read_log(out) if resume else []
    if ctx.main:
        atomic_write_text(out / "train.yaml", render_section(cfg), overwrite=True)  # check_run_folder
        log.info("training %s/%s on %s: %s", cfg.network.architecture, cfg.network.head,
                 ctx.device, description)
    best_metrics: dict = {}
    for epoch in range(start, cfg.epochs):
        tic = time.perf_counter()
        if isinstance(getattr(train_loader, "sampler", None), torch.utils.data.DistributedSampler):
            train_loader.sampler.set_epoch(epoch)
        train_loss = train_epoch(net, loss_fn, optimizer, train_loader, ctx, cfg.grad_clip,
                                 desc=f"epoch {epoch + 1}/{cfg.epochs}")
        metrics = validate(model, loss_fn, val_loader, ctx.device, heads)
        seconds = _all_max(time.perf_counter() - tic, ctx)
        row = {"epoch": epoch + 1, "train_loss": _all_mean(train_loss, ctx), **metrics,
               "seconds": round(seconds, 2)}
        rows.append(row)
        improved = metrics["val_loss"] < best
        best = min(best, metrics["val_loss"])
        if improved:
            best_metrics = {k: v for k, v in row.items()}
        if ctx.main:
            _save_epoch(out, model, cfg, description, row, rows, epoch, best, optimizer, improved)
            log.info("epoch %d: %s", epoch + 1,
                     ", ".join(f"{k} {v:.4g}" for k, v in row.items() if k != "epoch"))
    return best_metrics or _best_from_log(rows)


def _wrap_ddp(model, ctx: Context):
    if ctx.world == 1:
        return model
    from torch.nn.parallel import DistributedDataParallel
    ids = [ctx.device.index] if ctx.device.type == "cuda" else None
    return DistributedDataParallel(model, device_ids=ids)


def _all_mean(value: float, ctx: Context) -> float:
    if ctx.world == 1:
        return value
    t = torch.tensor([value], dtype=torch.float64)
    torch.distributed.all_reduce(t)
    return float(t) / ctx.world


def _all_max(value: float, ctx: Context) -> float:
    if ctx.world == 1:
        return value
    t = torch.tensor([value], dtype=torch.float64)
    torch.distributed.all_reduce(t, op=torch.distributed.ReduceOp.MAX)
    return float(t)


def _save_epoch(out, model, cfg, description, row, rows, epoch, best, optimizer, improved):
    plain = dataclasses.asdict(cfg)
    metrics = {k: float(v) for k, v in row.items()}
    if improved:
        save_checkpoint(out / "best.pt", model, cfg.network, train=plain, data=description,
                        metrics=metrics, epoch=epoch + 1)
    save_checkpoint(out / "last.pt", model, cfg.network, train=plain, data=description,
                    metrics=metrics, epoch=epoch + 1, optimizer=optimizer.state_dict(),
                    best_val_loss=float(best), rng=torch.get_rng_state())
    write_log(out, rows)


def _best_from_log(rows: list[dict]) -> dict:
    if not rows:
        return {}
    return min(rows, key=lambda r: float(r["val_loss"]))


def refresh_train_yaml(path: str | os.PathLike) -> None:
    """Rewrite a training YAML with every key of today's TrainConfig, keeping its values and its
    leading comment lines (run it when a config section gains a key)."""
    from epigraph_vo.config import load_train, render_section

    path = Path(path)
    lines = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        lines.append(line)
    text = "\n".join(lines + [render_section(load_train(path))]).rstrip("\n") + "\n"
    atomic_write_text(path, text, overwrite=True)  # rewriting it in place is the point
