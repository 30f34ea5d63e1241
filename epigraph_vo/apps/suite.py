"""The evaluation suite behind `epigraph-vo eval-sequence`: the paper's tables from one sequence.

``EvaluationSuite.run()`` reads as its steps:

1. the main table: every solver (classical baselines and each network model) at every spacing,
   each an :class:`~epigraph_vo.apps.pipeline.OdometryPipeline` run on every ``d``-th frame
   (from frame 0, and with ``suite.starts`` above 1 from further frames among the first ``d``:
   at wide spacings one stream is one draw of a chaotic run);
2. the k-NN ablation: one network model (suite.ablation_model, else the default) with each
   graph variant;
3. the BA profile: that model (else the first baseline) with ``ba.enabled``, the timing the
   pipeline reports for it, and the accuracy with and without BA;
4. the matcher statistics (:mod:`epigraph_vo.apps.match_stats`);
5. ``report.json``, ``report.md`` and the figures.

Every run keeps its own folder under ``runs/`` (poses, config used, timing, metrics), so a table
line can be traced to the files it came from. The core never imports rclpy.
"""
from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from epigraph_vo.config import SuiteConfig
from epigraph_vo.errors import EpigraphError
from epigraph_vo.apps.spacing import StridedFrames, offsets_for, rate_hz_of, start_frames

log = logging.getLogger(__name__)

ALIGN = "sim3"  # monocular: scale is unobservable, so estimates are Sim(3)-aligned before scoring
METRIC_KEYS = ("ate_rmse", "ape_t_mean", "ape_r_mean", "dte_mean", "dre_mean", "kitti_t_rel",
               "kitti_r_rel", "scale_ratio", "length_m", "n_poses")
BA_STAGES = ("window_ms", "residual_ms", "jacobian_ms")
MIN_FRAMES = 3  # a Sim(3) alignment needs three positions that are not on one line
MODEL_METHODS = ("network", "regressor")  # solver.method values whose rows name a model


class SuiteError(EpigraphError):
    """A sequence or suite config that cannot be evaluated (no ground truth, no solver to run)."""


@dataclass(frozen=True)
class SolverSpec:
    """One line of a table: ``method`` (ransac | magsac | network), the network ``model``, and
    for the ablation the graph ``variant`` the network sees (empty = the one it was trained with)."""

    method: str
    model: str = ""
    variant: str = ""

    @property
    def label(self) -> str:
        name = self.method if self.method not in MODEL_METHODS else f"{self.method}:{self.model or 'default'}"
        return f"{name}[{self.variant}]" if self.variant else name

    @property
    def slug(self) -> str:
        return "".join(c if c.isalnum() or c in "-_" else "_" for c in self.label)


def network_models(names: list) -> list[str]:
    """``["all"]`` -> every shipped graph-network head alone and each nullspace head with the
    default consensus (``benchmark_models``), then the regressors; other names pass through (a
    ``.pt`` path is a model)."""
    if "all" not in names:
        return [str(n) for n in names]
    from epigraph_vo.solvers.network import benchmark_models
    from epigraph_vo.solvers.regressor import available_regressors

    shipped = benchmark_models() + available_regressors()
    if not shipped:
        log.warning("no network models shipped in epigraph_vo/models: classical solvers only")
    return shipped + [str(n) for n in names if n != "all"]


def model_spec(name: str) -> SolverSpec:
    """The table line of a model name: a regressor's (CNN baseline) or a graph network's."""
    from epigraph_vo.solvers.regressor import is_regressor

    return SolverSpec("regressor" if is_regressor(name) else "network", name)


def ablated_network(cfg: SuiteConfig, specs: list[SolverSpec]) -> SolverSpec | None:
    """The network of the ablation and the BA profile: suite.ablation_model, else the default
    solver (``gcn3gat/nullspace`` with the config's consensus, however the row names it), else
    the first network row; None without one."""
    networks = [s for s in specs if s.method == "network"]
    if not networks:
        return None
    from epigraph_vo.solvers.network import DEFAULT_MODEL

    consensus = cfg.pipeline.solver.consensus
    wanted = ([cfg.ablation_model] if cfg.ablation_model
              else ["", DEFAULT_MODEL, f"{DEFAULT_MODEL}@{consensus}"])
    return next((s for s in networks if s.model in wanted), networks[0])


def solver_specs(cfg: SuiteConfig) -> list[SolverSpec]:
    """The main table's solvers: the classical baselines first, then every network model."""
    specs = [SolverSpec(m) for m in cfg.classical] + [model_spec(m) for m in network_models(cfg.models)]
    if not specs:
        raise SuiteError("nothing to evaluate: suite.classical and suite.models are both empty")
    return specs


def runtime_ms(per_frame_ms: dict, method: str = "network") -> dict:
    """Mean milliseconds per tracked frame (one that was matched): preprocessing (what the
    model needs before its forward pass: matching + graph, or a regressor's flow), the network
    output (forward pass + pose), a classical solver, and the total."""
    tracked = [i for i, v in enumerate(per_frame_ms.get("matching", [])) if v is not None]

    def mean(*stages: str):
        if not tracked or not any(s in per_frame_ms for s in stages):
            return None
        return float(np.mean([sum(per_frame_ms[s][i] or 0.0 for s in stages if s in per_frame_ms)
                              for i in tracked]))

    preprocessing = mean("flow") if method == "regressor" else mean("matching", "graph")
    return {"preprocessing": preprocessing, "matching": mean("matching"), "flow": mean("flow"),
            "graph": mean("graph"), "network": mean("network", "pose") if "network" in per_frame_ms else None,
            "solver": mean("solver"), "total": mean("total"), "n_tracked": len(tracked)}


def profile_ms(ba_timing: dict) -> dict:
    """The BA table: count, mean, median, p90 and max of each stage's per-window milliseconds,
    the landmarks per solved window, and the windows skipped (too few landmarks)."""
    from epigraph_vo.apps.pipeline import summarize_ms

    profile = {k: summarize_ms(ba_timing.get(k) or []) for k in BA_STAGES}
    profile["landmarks"] = summarize_ms(ba_timing.get("n_landmarks") or [])
    profile["n_skipped"] = int(ba_timing.get("n_skipped", 0))
    return profile


class EvaluationSuite:
    """Evaluate ``frames`` (iterable of Frame with ``len``) against ``gt`` = ``(stamps [M],
    T_w_c [M, 4, 4])`` and write the report into ``out_dir`` (which must exist and be empty).

    source: how the sequence was named (for the report).
    """

    def __init__(self, frames, gt: tuple | None, cfg: SuiteConfig, out_dir: str | Path,
                 source: str = "", progress: bool = True):
        if gt is None:
            raise SuiteError(f"{source or 'sequence'}: no ground truth, nothing to score against")
        self.frames, self.gt, self.cfg = frames, gt, cfg
        self.out, self.source, self.progress = Path(out_dir), source, progress
        self.rate_hz = rate_hz_of(frames, np.asarray(gt[0]))
        self.offsets = dict(zip(cfg.spacings, offsets_for(cfg.spacings, self.rate_hz)))
        self.starts = {s: start_frames(d, cfg.starts) for s, d in self.offsets.items()}
        self._check_spacings()
        self._runs: dict[tuple, dict] = {}
        self._evaluations: dict[tuple, object] = {}
        self._ba_timing: dict[tuple, dict | None] = {}
        self._bar = None  # the runs' progress bar while the tables are being run

    def run(self) -> dict:
        specs = solver_specs(self.cfg)
        n_frames = len(StridedFrames(self.frames, 1, self.cfg.max_frames))
        report = {"source": self.source, "created": time.strftime("%Y-%m-%d %H:%M:%S"),
                  "rate_hz": self.rate_hz, "n_frames": n_frames, "align": ALIGN,
                  "matcher": self.cfg.pipeline.matcher.name,
                  "spacings": [{"spacing_s": s, "offset": d, "starts": self.starts[s]}
                               for s, d in self.offsets.items()]}
        with self._progress(specs):
            report["runs"] = self._main_table(specs)
            report["ablation"] = self._ablation(specs)
            report["ba"] = self._ba_profile(specs)
        report["match_stats"] = self._match_stats()
        report["plots"] = self._plots(specs)
        self._write(report)
        return report

    # -- steps ---------------------------------------------------------------------------------

    def _main_table(self, specs: list[SolverSpec]) -> list[dict]:
        return [self._run(spec, s, start=k) for s in self.cfg.spacings for k in self.starts[s]
                for spec in specs]

    def _ablation(self, specs: list[SolverSpec]) -> dict:
        network = ablated_network(self.cfg, specs)
        if network is None:
            return {"skipped": "no network model to ablate (suite.models gave none)"}
        if not self.cfg.ablation_variants:
            return {"skipped": "suite.ablation_variants is empty"}
        spacing = self.cfg.ablation_spacing
        rows = [self._run(SolverSpec("network", network.model, v), spacing) for v in self.cfg.ablation_variants]
        return {"model": network.model, "spacing_s": spacing, "offset": self._offset(spacing), "rows": rows}

    def _ba_profile(self, specs: list[SolverSpec]) -> dict:
        if not self.cfg.ba_profile:
            return {"skipped": "suite.ba_profile is false"}
        spec = ablated_network(self.cfg, specs) or specs[0]
        spacing = self.cfg.ablation_spacing
        with_ba = self._run(spec, spacing, ba=True)
        ba_timing = self._ba_timing.get((spec, spacing, True, 0))
        if not ba_timing:
            return {"skipped": "the pipeline reported no BA timing (timing.json has no 'ba')",
                    "with_ba": with_ba}
        without = self._run(spec, spacing)
        return {"label": spec.label, "spacing_s": spacing, "offset": self._offset(spacing),
                "profile_ms": profile_ms(ba_timing), "with_ba": with_ba, "without_ba": without}

    def _match_stats(self) -> dict:
        from epigraph_vo.apps.match_stats import match_statistics
        from epigraph_vo.matching import make_matcher

        pipeline = self.cfg.pipeline
        rows = match_statistics(self.frames, self.gt, make_matcher(pipeline.matcher), self.cfg.spacings,
                                self.rate_hz, pipeline.graph.tau, self.cfg.match_stats_pairs,
                                self.cfg.max_frames, self.source, self.progress)
        return {"matcher": pipeline.matcher.name, "tau": pipeline.graph.tau,
                "rows": [r.to_dict() for r in rows]}

    def _plots(self, specs: list[SolverSpec]) -> list[str]:
        from epigraph_vo.apps import suite_plots

        written = []
        for spacing in self.cfg.spacings:
            results = {s.label: self._evaluations[(s, spacing, False, 0)] for s in specs
                       if self._evaluations[(s, spacing, False, 0)] is not None}
            if not results:  # no run of this spacing could be aligned: nothing to draw
                continue
            tag = f"{spacing:g}s"
            written += suite_plots.plot_spacing(results, self.out, tag, self.cfg.first_samples,
                                                f"{self.source} at {spacing:g} s")
        return [str(Path(p).relative_to(self.out)) for p in written]

    def _write(self, report: dict) -> None:
        from epigraph_vo.apps.report import render_markdown

        (self.out / "report.json").write_text(json.dumps(report, indent=1, default=_json_default) + "\n")
        (self.out / "report.md").write_text(render_markdown(report))

    def _check_spacings(self) -> None:
        """Every spacing must leave frames to align and score, before hours of runs are spent."""
        if not self.cfg.spacings:
            raise SuiteError("suite.spacings is empty")
        spacings = list(self.cfg.spacings) + [self.cfg.ablation_spacing]
        for spacing, offset in zip(spacings, offsets_for(spacings, self.rate_hz)):
            last = max(self.starts.get(spacing, [0]))
            if len(StridedFrames(self.frames, offset, self.cfg.max_frames, last)) < MIN_FRAMES:
                start = f" from frame {last}" if last else ""
                raise SuiteError(f"{self.source}: {spacing:g} s is {offset} frames at {self.rate_hz:.3g} Hz, "
                                 f"which leaves fewer than {MIN_FRAMES} of its frames{start} to evaluate")

    # -- one pipeline run ------------------------------------------------------------------------

    @contextlib.contextmanager
    def _progress(self, specs: list[SolverSpec]):
        """One bar over every pipeline run of the three tables (each run has its own frame bar)."""
        from tqdm import tqdm

        planned = {(s, sp, False, k) for s in specs for sp in self.cfg.spacings for k in self.starts[sp]}
        network = ablated_network(self.cfg, specs)
        if network is not None:
            planned |= {(SolverSpec("network", network.model, v), self.cfg.ablation_spacing, False, 0)
                        for v in self.cfg.ablation_variants}
        if self.cfg.ba_profile:
            ba_spec = network or specs[0]
            planned |= {(ba_spec, self.cfg.ablation_spacing, True, 0),
                        (ba_spec, self.cfg.ablation_spacing, False, 0)}
        with tqdm(total=len(planned), desc="eval-sequence", unit="run", disable=not self.progress) as bar:
            self._bar = bar
            try:
                yield
            finally:
                self._bar = None

    def _offset(self, spacing: float) -> int:
        return offsets_for([spacing], self.rate_hz)[0]

    def _run(self, spec: SolverSpec, spacing: float, ba: bool = False, start: int = 0) -> dict:
        """The table row of ``spec`` at ``spacing`` from frame ``start`` (run once, then reused)."""
        key = (spec, spacing, ba, start)
        if key not in self._runs:
            self._runs[key] = self._replay(*key)
            if self._bar is not None:
                self._bar.update()
        return dict(self._runs[key])

    def _replay(self, spec: SolverSpec, spacing: float, ba: bool, start: int) -> dict:
        from epigraph_vo.apps.pipeline import OdometryPipeline
        from epigraph_vo.odometry.visual_odometry import VisualOdometry

        offset = self._offset(spacing)
        cfg = self._pipeline_config(spec, ba, spacing)
        name = f"runs/{spacing:g}s{f'_from{start}' if start else ''}/{spec.slug}{'+ba' if ba else ''}"
        frames = StridedFrames(self.frames, offset, self.cfg.max_frames, start)
        vo = VisualOdometry(cfg)  # the ablation variant is the config's graph.variant
        result = OdometryPipeline(frames, cfg, self.out / name, gt=self.gt, vo=vo,
                                  progress=self.progress).run()
        evaluation, note = self._evaluate(result)
        self._evaluations[(spec, spacing, ba, start)] = evaluation
        self._ba_timing[(spec, spacing, ba, start)] = result.timing.get("ba")
        metrics = evaluation.to_dict() if evaluation is not None else dict.fromkeys(METRIC_KEYS)
        return {"label": spec.label, "method": spec.method, "model": spec.model,
                "variant": spec.variant, "spacing_s": spacing, "offset": offset, "start": start, "ba": ba,
                "dir": name, "n_frames": len(result.poses), "n_lost": int(result.n_lost),
                "tracked_by": result.timing.get("tracked_by", {}),
                "aligned": evaluation is not None, "note": note,
                "metrics": {k: metrics[k] for k in METRIC_KEYS},
                "runtime_ms": runtime_ms(result.timing.get("per_frame_ms", {}), spec.method)}

    def _pipeline_config(self, spec: SolverSpec, ba: bool, spacing: float):
        """The pipeline of one run. Its frames are ``spacing`` apart on purpose, so the gap
        that breaks a live stream (``odometry.max_gap_s``) is widened to twice the spacing."""
        base = self.cfg.pipeline
        solver = dataclasses.replace(base.solver, method=spec.method, model=spec.model or base.solver.model)
        graph = dataclasses.replace(base.graph, variant=spec.variant) if spec.variant else base.graph
        gap = max(base.odometry.max_gap_s, 2.0 * self._offset(spacing) / self.rate_hz)
        return dataclasses.replace(base, solver=solver, graph=graph,
                                   odometry=dataclasses.replace(base.odometry, max_gap_s=gap),
                                   ba=dataclasses.replace(base.ba, enabled=ba))

    def _evaluate(self, result):
        """``(evaluation, "")``, or ``(None, why)`` for a run that cannot be Sim(3)-aligned
        (lost frames can leave its positions on one line): that row says so, the others are
        still scored."""
        from epigraph_vo.apps.match_stats import gt_poses_at
        from epigraph_vo.evaluation.align import AlignmentError
        from epigraph_vo.evaluation.summary import evaluate

        try:
            return evaluate(gt_poses_at(result.stamps, self.gt, self.source), result.poses,
                            ALIGN), ""
        except AlignmentError as exc:
            log.warning("%s: not aligned: %s", result.out_dir, exc)
            return None, f"not aligned: {exc}"


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serializable: {type(value).__name__}")
