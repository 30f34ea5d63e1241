"""Offline odometry over a sequence: run the core, write the poses, evaluate, save what was used.

``OdometryPipeline.run()`` reads as its steps (after KISS-ICP's pipeline): run the core on every
frame, write the trajectory (KITTI and TUM, one pose per image, in order, so it lines up with the
ground truth line by line), write the odometry as a bag, save the config used and the timings,
and evaluate against the ground truth when there is one. The result folder is written under a
temporary name and renamed at the end, so an interrupted run leaves no half-written results.
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from epigraph_vo import config as config_mod
from epigraph_vo.errors import EpigraphError
from epigraph_vo.files import FOLDER, atomic_path, check_output
from epigraph_vo.odometry.estimate import OdometryEstimate

log = logging.getLogger(__name__)

STAMP_TOLERANCE_S = 1e-3  # ground truth is matched to the images by stamp within this


def associate(gt_stamps: np.ndarray, stamps: np.ndarray, tolerance: float = STAMP_TOLERANCE_S):
    """Index of the ground-truth stamp nearest to each of ``stamps``, or None if any is farther
    than ``tolerance`` seconds."""
    gt_stamps = np.asarray(gt_stamps, dtype=float)
    stamps = np.asarray(stamps, dtype=float)
    if gt_stamps.size == 0 or stamps.size == 0:
        return None
    order = np.argsort(gt_stamps)
    sorted_gt = gt_stamps[order]
    hi = np.clip(np.searchsorted(sorted_gt, stamps), 0, len(sorted_gt) - 1)
    lo = np.clip(hi - 1, 0, len(sorted_gt) - 1)
    best = np.where(np.abs(sorted_gt[lo] - stamps) < np.abs(sorted_gt[hi] - stamps), lo, hi)
    if np.max(np.abs(sorted_gt[best] - stamps)) > tolerance:
        return None
    return order[best]


@dataclass
class PipelineResult:
    """What a replay produced. poses: ``[N, 4, 4]`` T_odom_cam; stamps: ``[N]`` s."""

    out_dir: Path
    stamps: np.ndarray
    poses: np.ndarray
    n_lost: int
    timing: dict
    metrics: dict | None = None
    table: str = ""
    extra: dict = field(default_factory=dict)


def tracked_by_counts(estimates) -> dict[str, int]:
    """How many frames each step of the tracking chain gave (``OdometryEstimate.tracked_by``),
    every step named, in the chain's order."""
    from epigraph_vo.odometry.estimate import TRACKED_BY
    return {step: sum(e.tracked_by == step for e in estimates) for step in TRACKED_BY}


def summarize_ms(values: Sequence[float]) -> dict:
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "mean": float(v.mean()), "median": float(np.median(v)),
            "p90": float(np.percentile(v, 90)), "max": float(v.max())}


class PipelineError(EpigraphError):
    """An input the pipeline cannot evaluate as one trajectory."""


class OdometryPipeline:
    """Run :class:`~epigraph_vo.odometry.VisualOdometry` over ``frames`` and write ``out_dir``.

    frames: an iterable of ``Frame`` (with ``len`` for the progress bar where it has one).
    gt: optional ``(stamps [M], T_w_c [M, 4, 4])`` ground truth; it is matched to the images by
    stamp, so it may hold more poses than there are frames. overwrite: replace an existing
    ``out_dir`` (once the new one is complete); without it an existing one is an error.
    """

    def __init__(self, frames: Iterable, cfg, out_dir: str | Path, gt: tuple | None = None,
                 vo=None, progress: bool = True, bag_storage: str = "mcap", overwrite: bool = False):
        self.frames = frames
        self.overwrite = overwrite
        self.cfg = cfg
        self.out_dir = Path(out_dir)
        self.gt = gt
        self.progress = progress
        self.bag_storage = bag_storage
        if vo is None:
            from epigraph_vo.odometry.visual_odometry import VisualOdometry
            vo = VisualOdometry(cfg, record_keyframes=True)
        self.vo = vo
        self.estimates: list[OdometryEstimate] = []

    def run(self) -> PipelineResult:
        check_output(self.out_dir, FOLDER, self.overwrite, flag="")  # before, not after, the long part
        self._run_odometry()
        with atomic_path(self.out_dir, overwrite=self.overwrite) as tmp:
            tmp.mkdir()
            self._write_poses(tmp)
            self._write_odometry_bag(tmp)
            config_mod.save(self.cfg, tmp / "config_used.yaml")
            timing = self._write_timing(tmp)
            metrics, table = self._evaluate(tmp)
        return PipelineResult(self.out_dir, self._stamps(), self._poses(),
                              sum(e.lost for e in self.estimates), timing, metrics, table)

    # -- steps ---------------------------------------------------------------------------------

    def _run_odometry(self) -> None:
        import time

        from tqdm import tqdm

        from epigraph_vo.odometry.visual_odometry import overlapped

        total = len(self.frames) if hasattr(self.frames, "__len__") else None
        with tqdm(self.frames, total=total, desc="odometry", unit="frame", disable=not self.progress) as bar:
            run = overlapped(self.vo, bar) if self.cfg.odometry.overlap else map(self.vo.process, bar)
            tic = time.perf_counter()
            try:
                for est in run:
                    # end to end: reading the frame and the core, the period at which poses come
                    now = time.perf_counter()
                    elapsed, tic = 1e3 * (now - tic), now
                    if est is None:  # a stale or duplicate stamp: dropped, as the node drops it
                        continue
                    if est.restarted:  # the node starts a new trajectory; one evaluation needs one stream
                        raise PipelineError(f"{getattr(self.frames, 'path', 'the input')}: frame "
                                            f"{len(self.estimates)} (t={est.stamp:.3f}): the stamps jumped back before it"
                                            ": two streams in one input (a bag recorded twice?); replay "
                                            "evaluates one, so split it")
                    est.timing_ms["frame"] = elapsed
                    self.estimates.append(est)
                    if est.lost:
                        log.warning("frame %d (t=%.3f): tracking lost: %s", len(self.estimates) - 1,
                                    est.stamp, est.message)
            finally:
                self.vo.close()

    def _stamps(self) -> np.ndarray:
        return np.array([e.stamp for e in self.estimates], dtype=float)

    def _poses(self) -> np.ndarray:
        """The final trajectory: each pose re-chained from its keyframe's latest (refined) pose.

        Without bundle adjustment this is exactly what was estimated online; with it, poses
        follow the refinements that came after them (the odometry bag keeps the online ones).
        """
        final = self.vo.keyframe_poses
        poses = [final[e.keyframe_id] @ e.T_kf_cam if e.keyframe_id in final and e.T_kf_cam is not None
                 else e.T_odom_cam for e in self.estimates]
        return np.stack(poses) if poses else np.zeros((0, 4, 4))

    def _write_poses(self, out: Path) -> None:
        from epigraph_vo.evaluation import write_kitti, write_tum

        write_kitti(out / "trajectory.kitti", self._poses())
        write_tum(out / "trajectory.tum", self._stamps(), self._poses())

    def _write_odometry_bag(self, out: Path) -> None:
        from epigraph_vo.data.bag import write_odometry_bag

        write_odometry_bag(out / "odometry", self.estimates, self.cfg.ros, storage=self.bag_storage)

    def _write_timing(self, out: Path) -> dict:
        stages = sorted({k for e in self.estimates for k in e.timing_ms})
        per_frame = {k: [e.timing_ms.get(k) for e in self.estimates] for k in stages}
        timing = {"per_frame_ms": per_frame, "summary_ms": {k: summarize_ms(v) for k, v in per_frame.items()},
                  "n_frames": len(self.estimates), "n_lost": sum(e.lost for e in self.estimates),
                  "n_keyframes": sum(e.is_keyframe for e in self.estimates),
                  "tracked_by": tracked_by_counts(self.estimates)}
        if self.vo.mapper is not None:
            timing.update(self.vo.mapper.timing())
        (out / "timing.json").write_text(json.dumps(timing, indent=1))
        return timing

    def _evaluate(self, out: Path) -> tuple[dict | None, str]:
        if self.gt is None:
            return None, ""
        from epigraph_vo.evaluation import evaluate
        from epigraph_vo.evaluation.plot import plot_evaluation

        gt_stamps, gt_poses = self.gt
        idx = associate(gt_stamps, self._stamps())
        if idx is None:
            log.warning("ground truth does not cover every image stamp: not evaluated")
            return None, ""
        from epigraph_vo.errors import EpigraphError
        try:
            result = evaluate(np.asarray(gt_poses)[idx], self._poses(), "sim3")
        except EpigraphError as exc:  # e.g. too few or collinear poses to align: keep the run
            log.warning("trajectory not evaluated: %s", exc)
            return None, ""
        metrics = result.to_dict()
        (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
        table = result.format_table()
        (out / "metrics.txt").write_text(table + "\n")
        plot_evaluation(result, out / "trajectory.png", title=self.out_dir.name)
        return metrics, table
