"""A training run's folder, the same for every trained family (graph networks, CNN regressors).

A run writes :data:`RUN_FILES` into its folder after every epoch, each atomically, so Ctrl-C
leaves the last complete epoch; ``--resume`` continues from ``last.pt`` and ``train_log.csv``.
"""
from __future__ import annotations

import csv
import io
from pathlib import Path

from epigraph_vo.errors import EpigraphError
from epigraph_vo.files import atomic_write_text

RUN_FILES = ("train.yaml", "train_log.csv", "best.pt", "last.pt")  # what a run writes in its folder
LOG = "train_log.csv"


class TrainError(EpigraphError):
    """Training settings or an output folder that cannot be used."""


def check_run_folder(out: Path, resume: bool, force: bool) -> None:
    """Refuse, before any work, an ``out`` that is a file, or one holding another run's files
    unless ``resume`` (continue it) or ``force`` (start over) says what to do with them."""
    if out.exists() and not out.is_dir():
        raise TrainError(f"{out}: is a file; the training output is a folder")
    if resume and not (out / "last.pt").is_file():
        raise TrainError(f"{out}: --resume needs {out / 'last.pt'} from an earlier run")
    taken = [name for name in RUN_FILES if (out / name).exists()]
    if taken and not (resume or force):
        raise TrainError(f"{out}: holds an earlier run ({', '.join(taken)}); use --resume, "
                         "--force to start over, or another --out")


def write_log(out: Path, rows: list[dict]) -> None:
    """``train_log.csv``: one row of metrics per epoch so far."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(out / LOG, buf.getvalue(), overwrite=True)  # the run's own log, every epoch


def read_log(out: Path) -> list[dict]:
    """The rows of ``train_log.csv`` (none when the run has not finished an epoch)."""
    path = out / LOG
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def restore(ckpt: dict, out: Path, model, optimizer, what: str, name: str) -> tuple[int, float]:
    """Load ``last.pt``'s dict ``ckpt`` into model and optimizer: ``(next epoch, best val loss)``.

    ``what`` (network, regressor) and ``name`` (the run's model) make the error when the
    config builds another model than the run's.
    """
    import torch

    try:
        model.load_state_dict(ckpt["state_dict"], strict=True)
        optimizer.load_state_dict(ckpt["optimizer"])
    except (RuntimeError, ValueError, KeyError):
        raise TrainError(f"{out / 'last.pt'}: --resume with another {what} than the run's "
                         f"({name}); use its config") from None
    torch.set_rng_state(ckpt["rng"])
    return int(ckpt["epoch"]), float(ckpt["best_val_loss"])
