"""``RegressorSolver``: a CNN baseline behind the common solver interface.

It needs the two images, so it answers :meth:`solve_pair` (the odometry core passes the images
of every pair); the matches are not used. Timed stages: ``flow`` (Farneback, DiffPoseNet only),
``network`` (resize and forward pass) and ``refine`` (``diffposenet/fine``).

Names: ``posenet``, ``rpnet``, ``rpnet_plus``, ``diffposenet/coarse``, ``diffposenet/fine``
(the shipped weights in ``epigraph_vo/models/regressors/``), or a ``.pt`` path (``PATH/fine``
refines a DiffPoseNet checkpoint's pose on its flow).
"""
from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from epigraph_vo.errors import EpigraphError
from epigraph_vo.solvers.base import PoseEstimate, RelativePoseSolver
from epigraph_vo.timing import ms_since

log = logging.getLogger(__name__)

MODELS_DIR = Path(__file__).resolve().parents[1] / "models" / "regressors"
REFINE_WIDTH_PX = 384  # the fine refinement's flow is computed at this image width
FLOW_KERNEL_PX = 1.0  # its robust kernel, in pixels at that width (Farneback's accuracy there)
STAGES = ("coarse", "fine")


class RegressorSolverError(EpigraphError):
    """A regressor name that does not resolve to shipped or given weights."""


def available_regressors(models_dir: Path = MODELS_DIR) -> list[str]:
    """Names of the shipped regressors (DiffPoseNet's two stages share one file)."""
    names = []
    for path in sorted(Path(models_dir).glob("*.pt")):
        names += [f"{path.stem}/{s}" for s in STAGES] if path.stem == "diffposenet" else [path.stem]
    return names


def resolve_regressor(name: str, models_dir: Path = MODELS_DIR) -> tuple[Path, bool]:
    """``(checkpoint path, fine)`` of a regressor name."""
    stem, stage = name, ""
    if name.endswith(tuple(f"/{s}" for s in STAGES)):
        stem, _, stage = name.rpartition("/")
    path = Path(stem) if stem.endswith(".pt") else Path(models_dir) / f"{stem}.pt"
    if not path.is_file():
        known = ", ".join(available_regressors(models_dir)) or "none shipped"
        raise RegressorSolverError(f"{path}: no such regressor '{name}' (available: {known})")
    return path, stage == "fine"


def is_regressor(name: str) -> bool:
    """Whether a model name means a regressor: a regressor name, or a regressor checkpoint."""
    from epigraph_vo.regressors import ARCHITECTURES
    from epigraph_vo.regressors.checkpoint import RegressorCheckpointError, read_regressor

    stem = name.rpartition("/")[0] if name.endswith(tuple(f"/{s}" for s in STAGES)) else name
    if not stem.endswith(".pt"):
        return stem in ARCHITECTURES
    try:
        read_regressor(stem)
    except RegressorCheckpointError:
        return False
    return True


class RegressorSolver(RelativePoseSolver):
    """Relative pose regressed from the two images (``model``: a name for
    :func:`resolve_regressor`; ``device``: ``cpu``, ``cuda``, ``auto``; ``num_threads``: torch's
    CPU threads, 0 = leave torch's setting)."""

    name = "regressor"

    def __init__(self, model: str, device: str, num_threads: int = 0):
        import torch

        from epigraph_vo.regressors import FLOW_INPUT
        from epigraph_vo.regressors.checkpoint import load_regressor

        if device == "auto":
            device = "cuda" if torch.cuda.is_available() else "cpu"
        if num_threads > 0:
            torch.set_num_threads(num_threads)
        path, self.fine = resolve_regressor(model)
        self.model, self.cfg, _ = load_regressor(path, device)
        if self.fine and self.cfg.architecture not in FLOW_INPUT:
            raise RegressorSolverError(f"{path}: only a DiffPoseNet has a fine stage, not a {self.cfg.architecture}")
        self.device, self.model_name = device, model
        self.flow_input = self.cfg.architecture in FLOW_INPUT

    def solve(self, matches, K0, K1) -> PoseEstimate:
        return PoseEstimate.failure(len(matches), "regressor: needs the two images (solve_pair)")

    def solve_pair(self, matches, K0, K1, image0, image1) -> PoseEstimate:
        timing: dict = {}
        try:
            return self._solve(len(matches), np.asarray(K0, float), np.asarray(K1, float), image0, image1, timing)
        except Exception as exc:  # the odometry loop must go on: report, never raise
            log.warning("regressor %s failed: %s: %s", self.model_name, type(exc).__name__, exc)
            return PoseEstimate.failure(len(matches), f"regressor: {type(exc).__name__}: {exc}", timing)

    def embed(self, image0: np.ndarray, image1: np.ndarray) -> np.ndarray:
        """``[D]`` the pooled features the pose is regressed from (the t-SNE figure's)."""
        return self._forward(image0, image1, {})["embedding"][0].cpu().numpy()

    def _forward(self, image0, image1, timing: dict) -> dict:
        import torch

        from epigraph_vo.regressors.inputs import pair_tensor

        tic = time.perf_counter()
        x = pair_tensor(image0, image1, tuple(self.cfg.input_size), self.flow_input)
        if self.flow_input:
            timing["flow"] = ms_since(tic)
            tic = time.perf_counter()
        with torch.inference_mode():
            out = self.model(torch.from_numpy(x)[None].to(self.device))
        timing["network"] = ms_since(tic)
        return out

    def _solve(self, n: int, K0, K1, image0, image1, timing: dict) -> PoseEstimate:
        from epigraph_vo.geometry import quat_to_rot

        out = self._forward(image0, image1, timing)
        R = quat_to_rot(out["q"][0].double().cpu().numpy())
        t = out["t"][0].double().cpu().numpy()
        length = float(np.linalg.norm(t))
        if not (np.isfinite(R).all() and np.isfinite(t).all()) or length == 0.0:
            return PoseEstimate.failure(n, "regressor: no translation direction", timing)
        t = t / length
        if self.fine:
            tic = time.perf_counter()
            R, t = self._refined(R, t, K0, K1, image0, image1)
            timing["refine"] = ms_since(tic)
        # no matches are used: every match counts as support, so the odometry's inlier gate
        # (odometry.min_inliers) does not judge a regressor
        return PoseEstimate(R=R, t=t, inliers=np.ones(n, dtype=bool), scale=length, timing_ms=timing)

    def _refined(self, R, t, K0, K1, image0, image1):
        """DiffPoseNet's fine stage: the coarse pose refined on the flow's correspondences."""
        from epigraph_vo.geometry import mean_focal, normalize_points
        from epigraph_vo.geometry.refine import refine_relative_pose
        from epigraph_vo.regressors.flow import flow_correspondences

        scale = min(1.0, REFINE_WIDTH_PX / image0.shape[1])
        p0, p1 = flow_correspondences(image0, image1, scale)
        if len(p0) < 8:
            return R, t
        x1, x2 = normalize_points(p0, K0), normalize_points(p1, K1)
        focal = mean_focal(K0, K1)
        return refine_relative_pose([(R, t)], x1, x2, np.ones(len(x1)), FLOW_KERNEL_PX / (scale * focal))


def make_regressor_solver(cfg) -> RegressorSolver:
    """The regressor of a :class:`~epigraph_vo.config.Config` (``solver.model``)."""
    if not cfg.solver.model:
        raise RegressorSolverError("solver.method regressor needs solver.model (one of "
                                   f"{', '.join(available_regressors()) or 'none shipped'})")
    return RegressorSolver(cfg.solver.model, cfg.solver.device, cfg.solver.torch_threads)
