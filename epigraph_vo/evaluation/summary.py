"""One call that scores an estimated trajectory against ground truth: :func:`evaluate`."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from epigraph_vo.errors import EpigraphError
from epigraph_vo.evaluation.align import align_trajectory
from epigraph_vo.evaluation.metrics import (ape, distances, kitti_odometry_error, pair_errors,
                                            rms, rpe)


class EvaluationError(EpigraphError):
    """Trajectories that cannot be compared (different lengths, fewer than two poses)."""


@dataclass(frozen=True)
class EvaluationResult:
    """Summary figures (metres, degrees) and the per-frame series they came from.

    Arrays: ``gt``, ``est`` ``[N, 4, 4]`` (``est`` after alignment); ``distance`` ``[N]`` m along
    the ground truth; ``ape_t`` m, ``ape_r`` deg ``[N]``; ``rpe_t`` m, ``rpe_r`` deg, ``dre``,
    ``dte`` deg ``[N - 1]`` (frame i to i+1; ``dte`` is NaN where a frame did not move).
    """

    align: str
    gt: np.ndarray
    est: np.ndarray
    distance: np.ndarray
    ape_t: np.ndarray
    ape_r: np.ndarray
    rpe_t: np.ndarray
    rpe_r: np.ndarray
    dre: np.ndarray
    dte: np.ndarray
    kitti_t_rel: float  # % of distance, devkit segments 100-800 m; NaN when shorter than 100 m
    kitti_r_rel: float  # deg / 100 m
    scale_ratio: float  # path length of the estimate before alignment over the true one; NaN if no motion

    @property
    def length_m(self) -> float:
        return float(self.distance[-1])

    def to_dict(self) -> dict[str, float | int | None]:
        """The metrics JSON: undefined figures (NaN) become None (JSON null)."""
        values = {
            "ate_rmse": rms(self.ape_t), "ape_t_mean": np.mean(self.ape_t),
            "ape_r_mean": np.mean(self.ape_r), "rpe_t_rmse": rms(self.rpe_t),
            "rpe_r_rmse": rms(self.rpe_r), "dte_mean": _nanmean(self.dte),
            "dre_mean": np.mean(self.dre), "kitti_t_rel": self.kitti_t_rel,
            "kitti_r_rel": self.kitti_r_rel, "scale_ratio": self.scale_ratio,
            "length_m": self.length_m,
        }
        out: dict[str, float | int | None] = {k: _finite_or_none(v) for k, v in values.items()}
        out["n_poses"] = len(self.gt)
        return out

    def format_table(self) -> str:
        """A two-column text table of :meth:`to_dict`, with units."""
        d = self.to_dict()
        width = max(len(label) for label, _, _ in _ROWS)
        lines = [f"{'metric'.ljust(width)}  value   (alignment: {self.align})"]
        for label, key, fmt in _ROWS:
            value = "n/a" if d[key] is None else format(d[key], fmt)
            lines.append(f"{label.ljust(width)}  {value}")
        return "\n".join(lines)


_ROWS = (  # (label with unit, JSON key, number format)
    ("ATE RMSE [m]", "ate_rmse", ".4f"),
    ("APE translation mean [m]", "ape_t_mean", ".4f"),
    ("APE rotation mean [deg]", "ape_r_mean", ".4f"),
    ("RPE translation RMSE [m]", "rpe_t_rmse", ".4f"),
    ("RPE rotation RMSE [deg]", "rpe_r_rmse", ".4f"),
    ("DTE mean [deg]", "dte_mean", ".4f"),
    ("DRE mean [deg]", "dre_mean", ".4f"),
    ("KITTI t_rel [%]", "kitti_t_rel", ".3f"),
    ("KITTI r_rel [deg/100 m]", "kitti_r_rel", ".4f"),
    ("path length ratio, raw / true", "scale_ratio", ".3f"),
    ("length [m]", "length_m", ".1f"),
    ("poses", "n_poses", "d"),
)


def _nanmean(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(np.mean(finite)) if len(finite) else float("nan")


def _finite_or_none(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def evaluate(gt: np.ndarray, est: np.ndarray, align: str) -> EvaluationResult:
    """Score ``est`` against ``gt`` (both ``[N, 4, 4]`` ``T_w_c``, frame i with frame i).

    ``align`` (none | se3 | sim3 | scale) is applied to ``est`` before every metric, the KITTI
    metric included; DRE/DTE are unaffected by se3/sim3 (relative poses are frame-free). The
    exception is ``scale_ratio``, the unaligned estimate's path length over the true one: 1 where
    the odometry's metres are right, which a Sim(3)-aligned ATE cannot tell.
    """
    gt, est = np.asarray(gt, dtype=float), np.asarray(est, dtype=float)
    if len(gt) != len(est):
        raise EvaluationError(f"{len(gt)} ground-truth poses but {len(est)} estimated")
    if len(gt) < 2:
        raise EvaluationError(f"need at least 2 poses to evaluate, got {len(gt)}")
    aligned = align_trajectory(est, gt, align)
    ape_t, ape_r = ape(gt, aligned)
    rpe_t, rpe_r = rpe(gt, aligned)
    dre, dte = pair_errors(gt, aligned)
    kitti = kitti_odometry_error(gt, aligned)
    true_length = distances(gt)[-1]
    scale_ratio = distances(est)[-1] / true_length if true_length > 0 else float("nan")
    return EvaluationResult(align, gt, aligned, distances(gt), ape_t, ape_r, rpe_t, rpe_r,
                            dre, dte, kitti.t_rel, kitti.r_rel, scale_ratio)
