"""``NetworkSolver``: the relational pose network behind the common solver interface.

``solve(matches, K0, K1)``: (0) with ``solver.consensus`` set, the classical solver on every
match (timed ``consensus``); (1) build the epipolar graph (timed ``graph``), (2) run the network
(timed ``network``), (3) turn the chosen head's output into ``R``, ``t`` and the regressed scale
(timed ``pose``); (4) the consensus stage (:mod:`epigraph_vo.solvers.consensus`, timed
``guided`` and ``select``) or, without it, the nullspace head's refinement (timed ``refine``).
It never raises: any failure is a ``PoseEstimate.failure``.

Shipped models live in ``epigraph_vo/models/<architecture>.pt``; a model is named
``ARCHITECTURE/HEAD``, and names only trained heads. A checkpoint trained with the nullspace head
holds the regression head too, so it offers two:

- ``.../regression``: the paper's head, ``q`` and ``t`` regressed from the pooled graph;
- ``.../nullspace``: per-node inlier weights and their weighted eight-point solve; alone
  (``solver.consensus: none``) refined by a weighted robust Sampson refinement on the essential
  manifold (:func:`epigraph_vo.geometry.refine.refine_relative_pose`, timed ``refine``).

The robust finishing stage is a solver setting, not a head: ``solver.consensus`` (``poselib``,
``magsac``, ``both`` or ``none``). A model name may carry it as a suffix, ``MODEL@none``,
``MODEL@magsac`` (benchmark rows, ``--model``), which overrides ``solver.consensus`` for that
solver. The magnitude of ``t`` always comes from the regression head. A ``.pt`` path also names
a model.
"""
from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from epigraph_vo.errors import EpigraphError
from epigraph_vo.geometry import mean_focal
from epigraph_vo.matching.base import Matches
from epigraph_vo.solvers.consensus import CONSENSUS, Candidate, ConsensusStage
from epigraph_vo.solvers.base import PoseEstimate, RelativePoseSolver
from epigraph_vo.throttle import ThrottledWarnings, exception_kind
from epigraph_vo.timing import ms_since

log = logging.getLogger(__name__)
_warnings = ThrottledWarnings(log)

MODELS_DIR = Path(__file__).resolve().parents[1] / "models"
_SAID: set = set()  # (checkpoint, graph differences) already logged by checked_graph
DEFAULT_MODEL = "gcn3gat/nullspace"  # the default solver: this head with solver.consensus (MODEL_CARD.md)
HEAD_NAMES = ("regression", "nullspace")


class NetworkSolverError(EpigraphError):
    """A model name or checkpoint that does not resolve to shipped or given weights."""


def _trained_head(path: Path) -> str:
    from epigraph_vo.network.checkpoint import read_checkpoint
    return read_checkpoint(path)["head"]


def _heads_of(path: Path) -> tuple[str, ...]:
    return HEAD_NAMES if _trained_head(path) == "nullspace" else ("regression",)


def available_models(models_dir: Path = MODELS_DIR) -> list[str]:
    """``ARCHITECTURE/HEAD`` names of the shipped weights, sorted by file."""
    names = []
    for path in sorted(Path(models_dir).glob("*.pt")):
        names += [f"{path.stem}/{head}" for head in _heads_of(path)]
    return names


def resolve_model(name: str, models_dir: Path = MODELS_DIR) -> tuple[Path, str]:
    """``(checkpoint path, head)`` of a model name (empty = :data:`DEFAULT_MODEL`), an
    architecture alone (its checkpoint's own head) or a ``.pt`` path (``PATH[/HEAD]`` too)."""
    name = name or DEFAULT_MODEL
    if name.endswith("+magsac"):
        raise NetworkSolverError(f"'{name}': '+magsac' is not a head; name the model "
                                 f"'{name[:-len('+magsac')]}' and set solver.consensus: magsac "
                                 f"(or '{name[:-len('+magsac')]}@magsac')")
    stem, head = name, ""
    if name.endswith(tuple(f"/{h}" for h in HEAD_NAMES)):
        stem, _, head = name.rpartition("/")
    path = Path(stem) if stem.endswith(".pt") else Path(models_dir) / f"{stem}.pt"
    if not path.is_file():
        known = ", ".join(available_models(models_dir)) or "none shipped"
        raise NetworkSolverError(f"{path}: no such network model '{name}' (available: {known})")
    heads = _heads_of(path)
    head = head or _trained_head(path)
    if head not in heads:
        raise NetworkSolverError(f"{path}: offers heads {', '.join(heads)}, not '{head}'")
    return path, head


def split_consensus(name: str) -> tuple[str, str | None]:
    """``"MODEL@CONSENSUS"`` -> ``("MODEL", "CONSENSUS")``; a name without ``@`` -> ``(name,
    None)`` (the configured consensus stands)."""
    model, sep, consensus = name.rpartition("@")
    if not sep:
        return name, None
    if consensus not in CONSENSUS:
        raise NetworkSolverError(f"'{name}': unknown consensus '{consensus}' (known: "
                                 f"{', '.join(CONSENSUS)})")
    return model, consensus


def benchmark_models(consensus: str | None = None, models_dir: Path = MODELS_DIR) -> list[str]:
    """The rows a benchmark gives the shipped network: every head alone (``@none``) and each
    nullspace head with ``consensus`` (None: the default solver's, ``solver.consensus``'s
    default), sorted by file."""
    if consensus is None:
        from epigraph_vo.config import SolverConfig

        consensus = SolverConfig().consensus
    names = []
    for name in available_models(models_dir):
        names.append(f"{name}@none")
        if name.endswith("/nullspace") and consensus != "none":
            names.append(f"{name}@{consensus}")
    return names


class NetworkSolver(RelativePoseSolver):
    """Relative pose from the graph network.

    model: a name for :func:`resolve_model` (an ``@CONSENSUS`` suffix overrides ``consensus``);
    graph_cfg: the graph settings it builds its graphs with (the config's ``graph`` section: a
    change takes effect; node features other than the checkpoint's are refused, other settings
    than its training's are logged once); device: ``cpu``, ``cuda``... (``auto`` picks CUDA where
    available); num_threads: torch CPU threads, process-wide (0 = leave torch's setting);
    threshold_px, confidence, max_iterations, min_iterations: the classical solvers' (the
    consensus stage's);
    refine_kernel_px: the Geman-McClure kernel in pixels of the consensus stage's score and
    refinement, or without a consensus stage of the nullspace head's refinement (0 = the
    eight-point pose as it is); consensus: :data:`~epigraph_vo.solvers.consensus.CONSENSUS`;
    consensus_prior: the weight each match keeps in the consensus score beside the network's;
    min_support: the share of the classical pose's inliers a consensus candidate must explain;
    arc_deviation_deg, arc_min_support: the car's arc of the consensus stage (>= 90: none).
    """

    name = "network"

    def __init__(self, model: str, graph_cfg, *, device: str, num_threads: int, threshold_px: float,
                 confidence: float, max_iterations: int, refine_kernel_px: float, consensus: str,
                 consensus_prior: float, min_iterations: int, min_support: float,
                 arc_deviation_deg: float, arc_min_support: float):
        import torch

        from epigraph_vo.network.checkpoint import load_network

        if device == "auto":
            device = "cuda" if torch.cuda.is_available() else "cpu"
        if num_threads > 0:
            torch.set_num_threads(num_threads)
        model, suffix = split_consensus(model)
        consensus = suffix or consensus
        path, self.head = resolve_model(model)
        self.model, ckpt = load_network(path, device)
        self.device, self.consensus = device, consensus
        self.model_name = f"{Path(path).stem}/{self.head}@{consensus}"
        self.graph_cfg = checked_graph(graph_cfg, ckpt, path)
        self.refine_kernel_px = float(refine_kernel_px) if self.head != "regression" else 0.0
        self.stage = None if consensus == "none" else ConsensusStage(
            consensus, threshold_px, confidence, max_iterations, consensus_prior, refine_kernel_px,
            min_iterations, min_support, arc_deviation_deg, arc_min_support)
        self._warm_up()

    def _warm_up(self) -> None:
        """One solve on 64 synthetic matches: lazy imports and first-call set-up (PyG, torch
        kernels) are paid here, so the stage timings of real pairs are per-pair costs."""
        rng = np.random.default_rng(0)
        px = rng.uniform(0, 100, size=(64, 2))
        K = np.array([[100.0, 0, 50], [0, 100.0, 50], [0, 0, 1]])
        self._solve(Matches(px, px + rng.normal(size=px.shape), np.ones(64)), K, K, {})

    def solve(self, matches: Matches, K0: np.ndarray, K1: np.ndarray) -> PoseEstimate:
        timing: dict = {}
        try:
            return self._solve(matches, np.asarray(K0, float), np.asarray(K1, float), timing)
        except Exception as exc:  # the odometry loop must go on: report, never raise
            _warnings.warning(exception_kind("network", exc), f"network solver raised {type(exc).__name__}: {exc}",
                              exc_info=True)
            return PoseEstimate.failure(len(matches), f"network: {type(exc).__name__}: {exc}", timing)

    def _solve(self, matches, K0, K1, timing) -> PoseEstimate:
        import torch

        from epigraph_vo.graph import build_epipolar_graph
        from epigraph_vo.network.pose import head_poses

        if len(matches) < 8:
            return PoseEstimate.failure(len(matches), "network: fewer than 8 matches", timing)
        classical = None
        if self.stage is not None:
            tic = time.perf_counter()
            classical = self.stage.classical(matches, K0, K1)
            timing["consensus"] = ms_since(tic)
        first = (classical or {}).get("poselib")  # PoseLib's E0, not run twice
        tic = time.perf_counter()
        graph = build_epipolar_graph(matches.kpts0, matches.kpts1, K0, K1, self.graph_cfg,
                                     conf=matches.conf, device=self.device, first=first)
        timing["graph"] = ms_since(tic)
        tic = time.perf_counter()
        with torch.inference_mode():
            out = self.model(graph.data, nullspace=self.head != "regression")
        timing["network"] = ms_since(tic)
        tic = time.perf_counter()
        pose = head_poses(out, graph.data, self.head)[0]
        timing["pose"] = ms_since(tic)
        if self.stage is not None:
            return self._consensus(pose, out, graph, matches, K0, K1, classical, timing)
        if self.refine_kernel_px > 0:
            pose = self._weighted(pose, out, graph, K0, K1, timing)
        return self._estimate(pose, graph, len(matches), timing)

    def _weighted(self, pose, out, graph, K0, K1, timing):
        """The head's pose refined under its weights (:class:`WeightedProblem`, robust Sampson at
        ``solver.refine_kernel_px``): the head alone's answer, and a consensus candidate."""
        tic = time.perf_counter()
        refined = WeightedProblem.of_network(pose, out, graph, K0, K1, self.refine_kernel_px).refined()
        timing["refine"] = ms_since(tic)
        return refined

    def _consensus(self, pose, out, graph, matches, K0, K1, classical, timing) -> PoseEstimate:
        """The consensus stage over every match: the classical pose, the head's, the head's
        refined under its weights, the graph's second hypothesis E1 and PoseLib guided by the
        weights compete."""
        candidates = [Candidate(self.head, pose.R, pose.t)]
        if self.head != "regression" and self.refine_kernel_px > 0:
            weighted = self._weighted(pose, out, graph, K0, K1, timing)
            candidates.append(Candidate(f"{self.head}+weighted", weighted.R, weighted.t))
        hyp = graph.hypotheses
        if hyp is not None and hyp.ok:
            candidates.append(Candidate("E1", *hyp.poses[1]))
        weights = None
        if self.head != "regression":
            weights = np.zeros(len(matches))
            weights[graph.data.kept.cpu().numpy()] = out["weights"].detach().double().cpu().numpy()
        decision = self.stage.decide(matches, K0, K1, classical, candidates, weights, timing)
        if decision is None:
            return PoseEstimate.failure(len(matches), "network: no finite candidate pose", timing)
        return _estimate(decision, pose.scale, graph.n_nodes, timing)

    def inlier_weights(self, matches: Matches, K0: np.ndarray, K1: np.ndarray) -> np.ndarray:
        """``[N]`` the nullspace head's inlier weights in [0, 1] of every match (0 where the
        graph left a match out), on the graph the solver would build."""
        import torch

        from epigraph_vo.graph import build_epipolar_graph

        if self.head == "regression":
            raise NetworkSolverError(f"{self.model_name}: the regression head has no weights")
        K0, K1 = np.asarray(K0, float), np.asarray(K1, float)
        graph = build_epipolar_graph(matches.kpts0, matches.kpts1, K0, K1, self.graph_cfg,
                                     conf=matches.conf, device=self.device)
        with torch.inference_mode():
            out = self.model(graph.data)
        weights = np.zeros(len(matches))
        weights[graph.data.kept.cpu().numpy()] = out["weights"].double().cpu().numpy()
        return weights

    @staticmethod
    def _estimate(pose, graph, n: int, timing: dict) -> PoseEstimate:
        if not (np.isfinite(pose.R).all() and np.isfinite(pose.t).all()):
            return PoseEstimate.failure(n, "network: non-finite pose", timing)
        inliers = np.zeros(n, dtype=bool)
        inliers[graph.data.kept.cpu().numpy()[pose.support]] = True
        message = f"graph fallback: {graph.fallback}" if graph.fallback else ""
        return PoseEstimate(R=pose.R, t=pose.t, inliers=inliers, scale=pose.scale,
                            n_nodes=graph.n_nodes, timing_ms=timing, message=message)


class WeightedProblem:
    """The network's weighted matches of one pair, for the nullspace head's refinement.

    pose: the nullspace head's ``HeadPose``; starts: ``(R, t)`` starting poses (the eight-point
    pose and the regression head's, :meth:`of_network`); x1, x2 ``[N, 3]`` normalized points;
    weights ``[N]``; scale: the kernel in normalized units. Its cost is the weighted
    Geman-McClure cost of the Sampson errors (:func:`epigraph_vo.geometry.refine.robust_cost`).
    """

    def __init__(self, pose, starts, x1, x2, weights, scale: float):
        self.pose, self.starts, self.x1, self.x2 = pose, starts, x1, x2
        self.weights, self.scale = weights, float(scale)

    @classmethod
    def of_network(cls, pose, out, graph, K0, K1, kernel_px: float) -> "WeightedProblem":
        from epigraph_vo.network.pose import head_poses

        regressed = head_poses(out, graph.data, "regression")[0]
        x = graph.data.x.detach().double().cpu().numpy()
        return cls(pose, [(pose.R, pose.t), (regressed.R, regressed.t)], x[:, 0:3], x[:, 3:6],
                   out["weights"].detach().double().cpu().numpy(), kernel_px / mean_focal(K0, K1))

    def cost(self, R, t) -> float:
        from epigraph_vo.geometry.refine import robust_cost
        return robust_cost(R, t, self.x1, self.x2, self.weights, self.scale)

    def refined(self):
        """The nullspace pose refined from both starts (the lower cost wins)."""
        from epigraph_vo.geometry.refine import refine_relative_pose
        R, t = refine_relative_pose(self.starts, self.x1, self.x2, self.weights, self.scale)
        return self.pose._replace(R=R, t=t)


def checked_graph(graph_cfg, ckpt: dict, path):
    """``graph_cfg`` if it builds the node features the checkpoint's network reads, else a
    :class:`NetworkSolverError` naming the key; settings that differ from the network's training
    (``k``, ``tau``, ...) take effect, with one log line."""
    import dataclasses

    from epigraph_vo.graph.nodes import feature_width
    from epigraph_vo.network.model import NODE_FEATURES_OF

    net = ckpt["network"]
    trained = dict(ckpt.get("train", {}).get("graph", {}))
    inputs = net.get("inputs", "coordinates")
    if (graph_cfg.node_features, feature_width(graph_cfg)) != (NODE_FEATURES_OF[inputs], net["in_features"]):
        raise NetworkSolverError(
            f"{path}: the network reads {net['in_features']} {inputs} node features; this config "
            f"builds {feature_width(graph_cfg)} (graph.node_features: {graph_cfg.node_features}, "
            f"graph.extra_features: {str(graph_cfg.extra_features).lower()}): set them as it was trained")
    differ = {k: (trained[k], v) for k, v in dataclasses.asdict(graph_cfg).items()
              if k in trained and trained[k] != v}
    line = ", ".join(f"graph.{k}={new!r} (trained {old!r})" for k, (old, new) in differ.items())
    if differ and (str(path), line) not in _SAID:
        _SAID.add((str(path), line))  # once per checkpoint and settings, not once per solver built
        log.info("%s: graph settings other than its training's: %s", path, line)
    return graph_cfg


def _estimate(decision, scale, n_nodes: int, timing: dict) -> PoseEstimate:
    """The :class:`PoseEstimate` of a consensus ``decision``: its runners-up as estimates, and
    the winner the car's arc displaced as ``displaced``."""
    runners_up = tuple(PoseEstimate(R=np.asarray(c.R, float), t=np.asarray(c.t, float), inliers=inliers,
                                    scale=scale, n_nodes=n_nodes, message=f"consensus: {c.source}")
                       for c, inliers in decision.runners_up)
    displaced = None if decision.displaced is None else _estimate(decision.displaced, scale, n_nodes, timing)
    return PoseEstimate(R=decision.R, t=decision.t, inliers=decision.inliers, scale=scale, n_nodes=n_nodes,
                        timing_ms=timing, message=f"consensus: {decision.source}", runners_up=runners_up,
                        displaced=displaced)


def make_network_solver(cfg) -> NetworkSolver:
    """The network solver of a :class:`epigraph_vo.config.Config`: ``solver.model`` on graphs
    built by ``graph``, with the ``solver`` section's consensus stage."""
    sv = cfg.solver
    return NetworkSolver(sv.model, cfg.graph, device=sv.device, num_threads=sv.torch_threads,
                         threshold_px=sv.threshold_px, confidence=sv.confidence,
                         max_iterations=sv.poselib_max_iterations,
                         refine_kernel_px=sv.refine_kernel_px, consensus=sv.consensus,
                         consensus_prior=sv.consensus_prior,
                         min_iterations=sv.poselib_min_iterations,
                         min_support=sv.consensus_min_support,
                         arc_deviation_deg=cfg.odometry.max_arc_deviation_deg,
                         arc_min_support=sv.arc_min_support)
