"""Two-view pose benchmark: several solvers on the same :class:`PairSample` s, scored by the
paper's DRE and DTE (degrees) and the pose AUC.

A failed estimate (``PoseEstimate.ok`` False) scores as an error of 180 degrees in the medians and
as a miss in the success rate and the AUC, so a solver cannot look better by giving up.
"""
from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping

import numpy as np

from epigraph_vo.data.pairs import PairSample
from epigraph_vo.errors import EpigraphError
from epigraph_vo.evaluation.metrics import dre_deg, dte_deg, pose_auc
from epigraph_vo.solvers.base import PoseEstimate, RelativePoseSolver

SUCCESS_DEG = 5.0  # a pair is solved when max(DRE, DTE) is below this
AUC_THRESHOLDS_DEG = (5, 10, 20)
FAILED_DEG = 180.0  # the error of a failed estimate
CLASSICAL = ("ransac", "magsac", "poselib")  # OpenCV RANSAC, USAC_MAGSAC (MAGSAC++), PoseLib
PRIOR = "straight-prior"  # the motion prior as a reference row (StraightPrior)
REFERENCES = ("magsac", "poselib")  # "the best classical solver" is the better of these per group
TIE_DEG = 1e-3  # two answers closer than this in max(DRE, DTE) are the same pose (a tie)
BOOTSTRAP = 2000  # resamples of the pairs for the confidence interval of a difference of medians

log = logging.getLogger(__name__)


class BenchmarkError(EpigraphError):
    """A benchmark request (outlier ratios, solver names) that cannot run."""


class StraightPrior(RelativePoseSolver):
    """A reference, not an estimator: it ignores the matches and answers "no rotation, straight
    ahead" (``R = I``, camera 2 one unit along camera 1's +z, so ``t = (0, 0, -1)``). What a
    solver scores beyond this row on car-like motion is what it takes from the matches."""

    name = PRIOR

    def solve(self, matches, K0, K1) -> PoseEstimate:
        return PoseEstimate(R=np.eye(3), t=np.array([0.0, 0.0, -1.0]),
                            inliers=np.zeros(len(matches), dtype=bool))


def network_models() -> list[str]:
    """The shipped network's benchmark rows: every ``ARCHITECTURE/HEAD`` alone (``@none``) and
    each nullspace head with the default consensus stage (empty where none or no torch)."""
    try:
        from epigraph_vo.solvers.network import benchmark_models
    except ModuleNotFoundError as exc:
        log.warning("network models unavailable (%s)", exc)
        return []
    return benchmark_models()


def benchmark_names(models: str = "all") -> list[str]:
    """``"all"`` (the motion prior, the classical solvers, then every shipped network model and
    head, :func:`network_models`) or the names of a comma-separated list (``straight-prior``,
    ``ransac``, ``magsac``, ``poselib``, ``MODEL/HEAD[@CONSENSUS]``, a checkpoint path)."""
    names = [PRIOR, *CLASSICAL, *network_models()] if models == "all" else [
        m.strip() for m in models.split(",") if m.strip()]
    if not names:
        raise BenchmarkError(f"--models: no solver named in '{models}'")
    return names


def select_solvers(cfg, models: str = "all") -> dict[str, object]:
    """The solvers of :func:`benchmark_names` from the registry, by name.

    cfg: the :class:`epigraph_vo.config.Config` whose solver and graph settings they use.
    """
    from epigraph_vo.solvers import make_solver
    out = {}
    for name in benchmark_names(models):
        if name == PRIOR:
            out[name] = StraightPrior()
        elif name in CLASSICAL:
            out[name] = make_solver(cfg, name)
        else:  # a network model: ARCHITECTURE/HEAD or a checkpoint path
            solver_cfg = dataclasses.replace(cfg.solver, method="network", model=name)
            out[name] = make_solver(dataclasses.replace(cfg, solver=solver_cfg))
    return out


@dataclass
class PairErrors:
    """Per pair: rotation error ``dre [M]`` and translation-direction error ``dte [M]`` (degrees,
    NaN where the solver failed), solve time ``ms [M]`` (milliseconds, wall clock) and
    ``cpu_ms [M]`` (the process's CPU time over all its threads, fairer on a shared machine)."""

    dre: np.ndarray
    dte: np.ndarray
    ms: np.ndarray
    cpu_ms: np.ndarray

    @property
    def pose_error(self) -> np.ndarray:
        """``[M]`` ``max(DRE, DTE)`` in degrees, NaN where failed."""
        return np.maximum(self.dre, self.dte)


def solve_timed(solver, sample: PairSample):
    """``(PoseEstimate, wall ms, CPU ms)`` of one ``solver.solve`` on the sample's matches."""
    wall, cpu = time.perf_counter(), time.process_time()
    est = solver.solve(sample.matches, sample.K0, sample.K1)
    return est, 1000.0 * (time.perf_counter() - wall), 1000.0 * (time.process_time() - cpu)


def pairs_by_spacing(pairs: Iterable[PairSample], stride: int = 1) -> dict[int, list[PairSample]]:
    """Cached real pairs grouped by ``info["d"]`` (frames apart), in increasing ``d``, every
    ``stride``-th pair of each group (a stride below 1 keeps every pair)."""
    by_d: dict[int, list] = {}
    for pair in pairs:
        by_d.setdefault(int(pair.info.get("d", 0)), []).append(pair)
    return {d: by_d[d][::max(1, stride)] for d in sorted(by_d)}


def pose_errors(sample: PairSample, est) -> tuple[float, float]:
    """``(DRE, DTE)`` in degrees of a ``PoseEstimate`` against the truth (NaN if it failed)."""
    if not est.ok or not np.all(np.isfinite(est.R)) or not np.all(np.isfinite(est.t)):
        return float("nan"), float("nan")
    return float(dre_deg(sample.R, est.R)), float(dte_deg(sample.t, est.t))


def summarize(errors: PairErrors) -> dict:
    """The table's figures: medians (degrees), success rate and AUCs (fractions), ms per pair."""
    if len(errors.ms) == 0:
        raise BenchmarkError("no pairs to summarize")
    fill = lambda a: np.where(np.isnan(a), FAILED_DEG, a)  # noqa: E731
    worst = fill(errors.pose_error)
    out = {
        "pairs": int(len(errors.ms)),
        "median_dre_deg": float(np.median(fill(errors.dre))),
        "median_dte_deg": float(np.median(fill(errors.dte))),
        "median_max_deg": float(np.median(worst)),
        "success_rate": float(np.mean(worst < SUCCESS_DEG)),
        "failures": int(np.isnan(errors.pose_error).sum()),
        "ms_per_pair": float(np.mean(errors.ms)),
        "cpu_ms_per_pair": float(np.mean(errors.cpu_ms)),
    }
    aucs = pose_auc(errors.pose_error, AUC_THRESHOLDS_DEG)
    out.update({f"auc{t}": a for t, a in zip(AUC_THRESHOLDS_DEG, aucs)})
    return out


def run_benchmark(solvers: Mapping[str, object], groups: Mapping[str, Iterable[PairSample]],
                  progress: Callable[[int], None] | None = None,
                  per_pair: dict | None = None) -> list[dict]:
    """Every solver on every pair of every group (e.g. one group per outlier ratio).

    Returns one row per (group, solver): ``{"group": ..., "method": ..., **summarize(...)}``.
    ``progress(1)`` is called after each pair (all solvers done on it). Each solver first solves
    the very first pair once untimed, so one-off set-up (torch, OpenCV) is not billed to a pair.
    ``per_pair``: a dict to fill with ``{group: {solver: PairErrors}}``, for
    :func:`paired_rows`.
    """
    rows, warm = [], False
    for group, samples in groups.items():
        acc = {name: [] for name in solvers}
        for sample in samples:
            if not warm:
                for solver in solvers.values():
                    solver.solve(sample.matches, sample.K0, sample.K1)
                warm = True
            for name, solver in solvers.items():
                est, ms, cpu_ms = solve_timed(solver, sample)
                acc[name].append((*pose_errors(sample, est), ms, cpu_ms))
            if progress:
                progress(1)
        for name, per in acc.items():
            errors = PairErrors(*np.array(per, dtype=float).reshape(-1, 4).T)
            rows.append({"group": group, "method": name, **summarize(errors)})
            if per_pair is not None:
                per_pair.setdefault(group, {})[name] = errors
    return rows


def paired_comparison(a: np.ndarray, b: np.ndarray, seed: int = 0) -> dict:
    """Solver ``a`` against ``b`` on the same pairs, from their ``max(DRE, DTE) [M]`` (degrees;
    NaN where one failed, scored :data:`FAILED_DEG`).

    A median of a few hundred pairs moves by hundredths of a degree with the pairs drawn, so
    "at most the other's median" needs its spread: ``better``, ``tied``, ``worse`` (fractions of
    the pairs; a tie is within :data:`TIE_DEG`, the same pose), ``gmean_ratio`` (the geometric
    mean of ``a / b`` over the pairs both solve, below 1 where ``a`` is the more precise; None
    if none), ``median_diff_deg`` (``median(a) - median(b)``) and ``median_diff_ci95`` (its 95 %
    interval over :data:`BOOTSTRAP` resamples of the pairs, the same resample for both)."""
    fill = lambda x: np.where(np.isnan(x), FAILED_DEG, np.asarray(x, float))  # noqa: E731
    a, b = fill(a), fill(b)
    if len(a) != len(b) or len(a) == 0:
        raise BenchmarkError(f"paired comparison of {len(a)} and {len(b)} pairs")
    both = (a < SUCCESS_DEG) & (b < SUCCESS_DEG)
    ratio = None
    if both.any():
        ratio = float(np.exp(np.mean(np.log(np.maximum(a[both], 1e-9) / np.maximum(b[both], 1e-9)))))
    idx = np.random.default_rng(seed).integers(0, len(a), (BOOTSTRAP, len(a)))
    diffs = np.median(a[idx], axis=1) - np.median(b[idx], axis=1)
    return {"pairs": int(len(a)), "better": float(np.mean(a < b - TIE_DEG)),
            "tied": float(np.mean(np.abs(a - b) <= TIE_DEG)), "worse": float(np.mean(a > b + TIE_DEG)),
            "gmean_ratio": ratio,
            "median_diff_deg": float(np.median(a) - np.median(b)),
            "median_diff_ci95": [float(v) for v in np.quantile(diffs, [0.025, 0.975])]}


def paired_rows(rows: list[dict], per_pair: dict) -> list[dict]:
    """Every solver but the classical ones against the best classical solver of its group (of
    :data:`REFERENCES`, the lower median ``max(DRE, DTE)``, then the higher success rate), pair
    by pair (:func:`paired_comparison`); ``[]`` where no reference ran."""
    out = []
    for group, errors in per_pair.items():
        summary = {r["method"]: r for r in rows if r["group"] == group}
        refs = [m for m in REFERENCES if m in errors]
        if not refs:
            continue
        ref = min(refs, key=lambda m: (summary[m]["median_max_deg"], -summary[m]["success_rate"]))
        for name, e in errors.items():
            if name not in CLASSICAL and name != PRIOR:
                out.append({"group": group, "method": name, "reference": ref,
                            **paired_comparison(e.pose_error, errors[ref].pose_error)})
    return out


def paired_table(paired: list[dict], group_label: str = "outliers") -> str:
    """Rows of :func:`paired_rows` as a markdown table (percent, degrees)."""
    lines = [f"| {group_label} | method | against | better / tied / worse (%) | geometric mean "
             "ratio (both solved) | median difference (deg), 95 % interval |", "|" + "---|" * 6]
    for r in paired:
        lo, hi = r["median_diff_ci95"]
        ratio = "-" if r["gmean_ratio"] is None else f"{r['gmean_ratio']:.3f}"
        lines.append(f"| {r['group']} | {r['method']} | {r['reference']} | {100 * r['better']:.0f} / "
                     f"{100 * r['tied']:.0f} / {100 * r['worse']:.0f} | {ratio} | "
                     f"{r['median_diff_deg']:+.3f} [{lo:+.3f}, {hi:+.3f}] |")
    return "\n".join(lines)


def markdown_table(rows: list[dict], group_label: str = "outliers") -> str:
    """Rows of :func:`run_benchmark` as a markdown table (degrees, percent, milliseconds)."""
    head = (f"| {group_label} | method | median DRE (deg) | median DTE (deg) | success (%) | "
            "AUC@5 | AUC@10 | AUC@20 | ms/pair | CPU ms/pair | failed |")
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        lines.append(
            f"| {r['group']} | {r['method']} | {r['median_dre_deg']:.2f} | "
            f"{r['median_dte_deg']:.2f} | {100 * r['success_rate']:.1f} | {r['auc5']:.3f} | "
            f"{r['auc10']:.3f} | {r['auc20']:.3f} | {r['ms_per_pair']:.1f} | "
            f"{r['cpu_ms_per_pair']:.1f} | {r['failures']} |")
    return "\n".join(lines)


__all__ = ["BenchmarkError", "StraightPrior", "PRIOR", "network_models", "benchmark_names",
           "select_solvers", "PairErrors", "solve_timed", "pairs_by_spacing", "pose_errors", "summarize",
           "run_benchmark", "paired_comparison", "paired_rows", "paired_table", "markdown_table",
           "SUCCESS_DEG", "AUC_THRESHOLDS_DEG", "FAILED_DEG"]
