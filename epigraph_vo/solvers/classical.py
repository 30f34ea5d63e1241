"""The classical baselines: OpenCV's five-point RANSAC and MAGSAC++ (``USAC_MAGSAC``), each
followed by ``recoverPose``'s cheirality check, and PoseLib's LO-RANSAC over the five-point
solver with its robust (Cauchy) refinement on the inliers (Larsson, PoseLib, 2020).

With one camera the OpenCV solvers run on pixels with ``K``, so the threshold is in pixels as
OpenCV means it. With two different cameras the points are normalized by their own ``K^-1``
first and solved with an identity ``K``, the threshold divided by the mean focal length.
PoseLib takes both cameras as they are; its ``max_epipolar_error`` is in pixels too.

OpenCV's five-point RANSAC can stop on an internal assertion (``solvePoly``) for a degenerate
minimal sample on real frames. That never costs a frame: the solve is retried with other
samples (OpenCV's RNG reseeded), and after :data:`RETRIES` failed tries it falls back to PoseLib
on the same matches (the estimate's ``message`` says so).
"""
from __future__ import annotations

import logging
import time

import numpy as np

from epigraph_vo.geometry.camera import mean_focal, normalize_points
from epigraph_vo.matching.base import Matches
from epigraph_vo.solvers.base import PoseEstimate, RelativePoseSolver
from epigraph_vo.throttle import ThrottledWarnings, exception_kind
from epigraph_vo.timing import ms_since

log = logging.getLogger(__name__)
_warnings = ThrottledWarnings(log)

MIN_MATCHES = 5  # the five-point minimal problem
RETRIES = 3  # OpenCV solves tried (reseeded) before the PoseLib fallback


def _distinct(px: np.ndarray) -> int:
    """Distinct keypoints (to a thousandth of a pixel): copies add no constraint on E."""
    return len(np.unique(np.round(px, 3), axis=0))


class OpenCVEssentialSolver(RelativePoseSolver):
    """``cv2.findEssentialMat(method)`` then ``cv2.recoverPose``; inliers pass both."""

    name = "opencv"
    method_flag = "RANSAC"
    max_iters = 1000  # OpenCV's own default

    def __init__(self, threshold_px: float, confidence: float, fallback_iterations: int):
        """fallback_iterations: the iteration cap of the PoseLib solve that stands in where
        OpenCV keeps failing on a pair."""
        self.threshold_px = float(threshold_px)
        self.confidence = float(confidence)
        self.fallback = PoselibSolver(threshold_px, confidence, fallback_iterations)

    def solve(self, matches: Matches, K0: np.ndarray, K1: np.ndarray) -> PoseEstimate:
        tic = time.perf_counter()
        # contiguous: OpenCV misreads a strided K (KITTI's P[:, :3]) without a word
        K0, K1 = np.ascontiguousarray(K0, dtype=float), np.ascontiguousarray(K1, dtype=float)
        est = self._tries(matches, K0, K1)
        est.timing_ms["solver"] = ms_since(tic)
        return est

    def _tries(self, matches: Matches, K0: np.ndarray, K1: np.ndarray) -> PoseEstimate:
        """The solve, reseeded on an OpenCV error, then PoseLib's on the same matches."""
        import cv2
        why = ""
        for attempt in range(RETRIES):
            try:
                return self._solve(matches, K0, K1)
            except cv2.error as exc:  # e.g. solvePoly's assertion on a degenerate sample
                why = str(exc).strip().splitlines()[-1]
                log.debug("%s failed (try %d)", self.name, attempt + 1, exc_info=True)
                cv2.setRNGSeed(attempt + 1)
            except Exception as exc:  # anything else: the odometry loop goes on
                _warnings.warning(exception_kind(self.name, exc),
                                  f"{self.name} raised {type(exc).__name__}: {exc}", exc_info=True)
                return PoseEstimate.failure(len(matches), f"{self.name}: {type(exc).__name__}: "
                                            f"{str(exc).strip().splitlines()[-1]}")
        est = self.fallback.solve(matches, K0, K1)
        est.message = f"{self.name} failed {RETRIES} times ({why}): PoseLib's pose" + (
            "" if est.ok else f", which failed too ({est.message})")
        return est

    def _points(self, matches: Matches, K0: np.ndarray, K1: np.ndarray):
        """``(pts0, pts1, K, threshold)`` in OpenCV's terms (pixels, or normalized with K = I)."""
        p0, p1 = matches.kpts0.astype(np.float64), matches.kpts1.astype(np.float64)
        if np.allclose(K0, K1):
            return p0, p1, K0, self.threshold_px
        x0, x1 = normalize_points(p0, K0)[:, :2], normalize_points(p1, K1)[:, :2]
        return x0, x1, np.eye(3), self.threshold_px / mean_focal(K0, K1)

    def _solve(self, matches: Matches, K0: np.ndarray, K1: np.ndarray) -> PoseEstimate:
        import cv2
        n = len(matches)
        if n < MIN_MATCHES:
            return PoseEstimate.failure(n, f"{self.name}: {n} matches, need {MIN_MATCHES}")
        if not (np.isfinite(matches.kpts0).all() and np.isfinite(matches.kpts1).all()):
            return PoseEstimate.failure(n, f"{self.name}: non-finite keypoints")
        if min(_distinct(matches.kpts0), _distinct(matches.kpts1)) < MIN_MATCHES:
            return PoseEstimate.failure(n, f"{self.name}: degenerate matches (repeated keypoints)")
        p0, p1, K, thr = self._points(matches, K0, K1)
        E, mask = cv2.findEssentialMat(p0, p1, K, method=getattr(cv2, self.method_flag),
                                       prob=self.confidence, threshold=thr, maxIters=self.max_iters)
        if E is None or E.shape[0] < 3 or mask is None:
            return PoseEstimate.failure(n, f"{self.name}: no essential matrix")
        E = E[:3]  # several stacked solutions are possible; the first is the best scored
        n_good, R, t, pose_mask = cv2.recoverPose(E, p0, p1, K, mask=mask.copy())
        inliers = pose_mask.reshape(-1) > 0
        if n_good < MIN_MATCHES or not (np.isfinite(R).all() and np.isfinite(t).all()):
            return PoseEstimate.failure(n, f"{self.name}: {n_good} matches pass cheirality")
        return PoseEstimate(R=R, t=t.reshape(3) / np.linalg.norm(t), inliers=inliers)


class RansacSolver(OpenCVEssentialSolver):
    """OpenCV's five-point RANSAC (``cv2.RANSAC``)."""

    name = "ransac"
    method_flag = "RANSAC"


class MagsacSolver(OpenCVEssentialSolver):
    """OpenCV's MAGSAC++ (``cv2.USAC_MAGSAC``)."""

    name = "magsac"
    method_flag = "USAC_MAGSAC"


class PoselibSolver(RelativePoseSolver):
    """PoseLib's ``estimate_relative_pose``: LO-RANSAC over the five-point solver (cheirality
    inside), then a Cauchy-robust refinement on the inliers.

    threshold_px: ``max_epipolar_error`` (Sampson error in pixels); confidence: its
    ``success_prob``; max_iterations: its RANSAC cap (each costs ~15 us: 10000 are ~0.15 s).
    """

    name = "poselib"

    def __init__(self, threshold_px: float, confidence: float, max_iterations: int,
                 min_iterations: int = 1000):
        """min_iterations: the iterations PoseLib draws before its adaptive stop may end the
        search (capped by max_iterations); 1000 is PoseLib's own RansacOptions default, which
        the epipolar graph's hypotheses keep (its networks were trained on them)."""
        self.threshold_px = float(threshold_px)
        self.confidence = float(confidence)
        self.max_iterations = int(max_iterations)
        self.min_iterations = int(min_iterations)

    def solve(self, matches: Matches, K0: np.ndarray, K1: np.ndarray) -> PoseEstimate:
        tic = time.perf_counter()
        n = len(matches)
        try:
            est = self._solve(matches, np.asarray(K0, dtype=float), np.asarray(K1, dtype=float))
        except Exception as exc:  # noqa: BLE001 - a solver reports, never raises
            log.debug("poselib failed", exc_info=True)
            est = PoseEstimate.failure(n, f"poselib: {exc}")
        est.timing_ms["solver"] = ms_since(tic)
        return est

    def _solve(self, matches, K0, K1) -> PoseEstimate:
        import poselib
        n = len(matches)
        if n < MIN_MATCHES:
            return PoseEstimate.failure(n, f"poselib: {n} matches, need {MIN_MATCHES}")
        if not (np.isfinite(matches.kpts0).all() and np.isfinite(matches.kpts1).all()):
            return PoseEstimate.failure(n, "poselib: non-finite keypoints")
        if min(_distinct(matches.kpts0), _distinct(matches.kpts1)) < MIN_MATCHES:
            return PoseEstimate.failure(n, "poselib: degenerate matches (repeated keypoints)")
        ransac = {"max_epipolar_error": self.threshold_px, "success_prob": self.confidence,
                  "max_iterations": self.max_iterations,
                  "min_iterations": min(self.min_iterations, self.max_iterations)}
        pose, info = poselib.estimate_relative_pose(
            matches.kpts0.astype(np.float64), matches.kpts1.astype(np.float64),
            poselib_camera(K0), poselib_camera(K1), ransac, {})
        inliers = np.asarray(info["inliers"], dtype=bool)
        R, t = np.asarray(pose.R, float), np.asarray(pose.t, float)
        if inliers.sum() < MIN_MATCHES or not (np.isfinite(R).all() and np.isfinite(t).all()) \
                or np.linalg.norm(t) == 0:
            return PoseEstimate.failure(n, f"poselib: {int(inliers.sum())} inliers")
        return PoseEstimate(R=R, t=t / np.linalg.norm(t), inliers=inliers)


def poselib_camera(K: np.ndarray) -> dict:
    """PoseLib's ``PINHOLE`` camera dict of ``K`` (the size only labels it: twice the centre)."""
    return {"model": "PINHOLE", "width": int(round(2 * K[0, 2] + 1)),
            "height": int(round(2 * K[1, 2] + 1)),
            "params": [float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])]}


CLASSICAL = ("ransac", "magsac", "poselib")


def make_classical(name: str, solver_cfg) -> RelativePoseSolver:
    """The classical solver ``name`` with the ``solver`` section's threshold and confidence (and
    PoseLib's iteration cap)."""
    if name == "poselib":
        return PoselibSolver(solver_cfg.threshold_px, solver_cfg.confidence,
                             solver_cfg.poselib_max_iterations, solver_cfg.poselib_min_iterations)
    cls = {"ransac": RansacSolver, "magsac": MagsacSolver}[name]
    return cls(solver_cfg.threshold_px, solver_cfg.confidence, solver_cfg.poselib_max_iterations)
