"""The network solver's consensus stage: a robust estimator over *all* matches, guided by the
network's per-match inlier weights, with the classical solvers' own answers among its candidates.

``solver.consensus`` names the classical solver (``poselib``, ``magsac`` or ``both``; ``none``
skips the stage and the network's head answers alone). For one pair
(:meth:`ConsensusStage.decide`):

1. the classical solver (with ``both``: PoseLib and MAGSAC++) runs on every match, as it would
   alone: its pose is a candidate (run first, by :meth:`ConsensusStage.classical`; PoseLib's is
   also the graph's ``E0``);
2. PoseLib's LO-RANSAC runs again, drawing its hypotheses from the matches the network trusts
   (weight >= 0.5, at least the :data:`MIN_TRUSTED` best): the network's weights guide where
   hypotheses come from, as in NG-RANSAC (Brachmann and Rother 2019); its pose is then judged
   and refined on *all* matches like every other candidate, so the matches the network
   distrusts are never dropped. (PROSAC ordering by the weights, tried first, does not propose
   the network's motion: PoseLib scores PROSAC's hypotheses by the unweighted MSAC and keeps
   sampling, so it ends at the largest consensus whatever the order.)
3. the network head's own pose, that pose refined under the network's weights (the answer of
   ``solver.consensus: none``) and the second consensus ``E1`` of the graph are candidates too;
4. every candidate is scored on all matches by its weighted support: the sum, over the matches
   it explains (Sampson error below ``solver.threshold_px``), of ``prior + (1 - prior) w_i``
   (``solver.consensus_prior``; ``prior = 1`` counts the inliers, the classical score). The best
   supported candidate says which motion the pair shows; the candidates within
   ``solver.consensus_same_motion_deg`` of it (rotation and translation direction) are that
   motion;
5. of them, the one of the lowest robust cost, the Geman-McClure cost of the weighted Sampson
   errors at the kernel scale ``solver.refine_kernel_px`` (a smooth, bounded MSAC), is refined on
   all matches under that cost (:func:`epigraph_vo.geometry.refine.refine_relative_pose`), and
   the refined pose stands where it costs no more.

Why the support decides the motion, and the cost only finishes it. The stage first took the
candidate of the lowest weighted cost among those that explain as many matches as the classical
pose (a support gate). On the tuning drives' pairs 10 frames apart that gate refused the right
candidate in a tenth of the pairs (61 % and 78 % solved, seeds 56 and 57, against 71 % and 84 %
now): a cost at a 0.5 px kernel ranks poses by how tightly they fit, which tells a good pose from
a slightly better one, not one motion from another. The support counts the matches each motion
explains, as RANSAC does, with the network's weight on each. (A truncated-quadratic MSAC score at
the inlier threshold and PoseLib's Cauchy refinement on all matches were tried before it:
docs/NETWORK.md.)

The classical solvers' poses are always among the candidates. With ``prior = 1`` the motion is
the one of the most inliers, the classical solvers' own criterion, and the network only proposes
and refines. With ``prior < 1`` the network may overrule a larger consensus where the matches it
trusts support another motion better (repeated structure at 90 % outliers outvotes the true
motion).
"""
from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from epigraph_vo.evaluation.metrics import dre_deg, dte_deg
from epigraph_vo.geometry import mean_focal, normalize_points
from epigraph_vo.geometry.epipolar import sampson_residuals
from epigraph_vo.geometry.refine import geman_mcclure, refine_relative_pose
from epigraph_vo.geometry.se3 import skew
from epigraph_vo.timing import ms_since

CONSENSUS = ("poselib", "magsac", "both", "none")
MIN_TRUSTED = 16  # the guided run samples from at least this many of the highest weights
TRUSTED = 0.5  # weight from which the network trusts a match


class Candidate(NamedTuple):
    """A pose ``X_2 = R X_1 + t`` (``|t| = 1``) proposed by ``source``."""

    source: str
    R: np.ndarray
    t: np.ndarray


class Decision(NamedTuple):
    """The stage's answer: the pose, its inliers ``[N]`` (Sampson error below the threshold),
    which candidate won (``source``, ``+refined`` where the refinement stood), and its cost."""

    R: np.ndarray
    t: np.ndarray
    inliers: np.ndarray
    source: str
    cost: float


def sampson_px(R, t, x1: np.ndarray, x2: np.ndarray, focal: float) -> np.ndarray:
    """``[N]`` absolute Sampson errors in pixels of pose ``(R, t)`` on normalized ``[N, 3]``."""
    t = np.asarray(t, float) / max(np.linalg.norm(t), 1e-300)
    return np.abs(sampson_residuals(skew(t) @ np.asarray(R, float), x1, x2)) * focal


class ConsensusStage:
    """method: :data:`CONSENSUS` but ``none`` (the caller skips the stage then); threshold_px, confidence: the classical
    solvers' (threshold_px also decides the inliers of the answer); max_iterations: PoseLib's
    cap and min_iterations its draws before the adaptive stop (those of the classical PoseLib
    solver, so its candidate is that solver's own answer); prior: the weight every match keeps
    in the support and the cost; kernel_px: the cost's and the refinement's Geman-McClure scale;
    same_motion_deg: the angle within which two candidates are one motion.
    ``solvers``: the classical solvers by name, run in that order by :meth:`classical`."""

    def __init__(self, method: str, threshold_px: float, confidence: float,
                 max_iterations: int, prior: float, kernel_px: float, min_iterations: int,
                 same_motion_deg: float):
        from epigraph_vo.solvers.classical import MagsacSolver, PoselibSolver

        self.method, self.threshold_px, self.prior = method, float(threshold_px), float(prior)
        self.same_motion_deg = float(same_motion_deg)
        self.kernel_px = float(kernel_px)
        self.poselib = PoselibSolver(threshold_px, confidence, max_iterations, min_iterations)
        magsac = MagsacSolver(threshold_px, confidence, max_iterations)
        self.solvers = {"poselib": {"poselib": self.poselib}, "magsac": {"magsac": magsac},
                        "both": {"poselib": self.poselib, "magsac": magsac}}[method]

    def classical(self, matches, K0, K1) -> dict:
        """``{name: PoseEstimate}``: each classical solver's own estimate on every match."""
        return {name: solver.solve(matches, K0, K1) for name, solver in self.solvers.items()}

    def decide(self, matches, K0, K1, classical: dict, candidates: list[Candidate],
               weights: np.ndarray | None, timing: dict) -> Decision | None:
        """Steps 2-5 on ``matches`` (pixels), the classical estimates (:meth:`classical`) and
        the network's ``candidates``; ``weights [N]`` in [0, 1] over every match (None: no
        weights, every match counts fully and there is no guided run). None where no candidate
        is finite."""
        tic = time.perf_counter()
        focal = mean_focal(K0, K1)
        x1, x2 = normalize_points(matches.kpts0, K0), normalize_points(matches.kpts1, K1)
        pool = [Candidate(name, est.R, est.t) for name, est in classical.items() if est.ok]
        pool += list(candidates)
        if weights is not None:
            guided = self.poselib.solve(matches.subset(_trusted(weights)), K0, K1)
            if guided.ok:
                pool.append(Candidate("guided", guided.R, guided.t))
        timing["guided"] = ms_since(tic)
        tic = time.perf_counter()
        w = np.ones(len(matches)) if weights is None else \
            self.prior + (1.0 - self.prior) * np.asarray(weights, float)
        pool = [c for c in pool if np.isfinite(c.R).all() and np.isfinite(c.t).all()]
        if not pool:
            return None
        errors = {id(c): sampson_px(c.R, c.t, x1, x2, focal) for c in pool}
        winner = max(pool, key=lambda c: float(w[errors[id(c)] < self.threshold_px].sum()))
        motion = [c for c in pool if self._same_motion(c, winner)]
        cost = {id(c): geman_mcclure(errors[id(c)], w, self.kernel_px ** 2) for c in motion}
        best = min(motion, key=lambda c: cost[id(c)])
        decision = self._refined(best, cost[id(best)], errors[id(best)], x1, x2, w, focal)
        timing["select"] = ms_since(tic)
        return decision

    def _same_motion(self, a: Candidate, b: Candidate) -> bool:
        """Whether two poses are one motion: rotations and translation directions within
        ``same_motion_deg`` (the sign of ``t`` counts: a flipped translation is another motion)."""
        return bool(max(dre_deg(a.R, b.R), dte_deg(a.t, b.t)) <= self.same_motion_deg)

    def _refined(self, best: Candidate, cost: float, errors_px: np.ndarray, x1, x2, w,
                 focal: float) -> Decision:
        """Step 5: ``best`` (its Sampson errors ``errors_px``) refined under the weighted robust
        cost on every match, kept if no costlier."""
        R, t, source = best.R, best.t, best.source
        R2, t2 = refine_relative_pose([(R, t)], x1, x2, w, self.kernel_px / focal)
        if np.isfinite(R2).all() and np.isfinite(t2).all():
            errors2 = sampson_px(R2, t2, x1, x2, focal)
            cost2 = geman_mcclure(errors2, w, self.kernel_px ** 2)
            if cost2 <= cost:
                R, t, cost, source, errors_px = R2, t2, cost2, f"{source}+refined", errors2
        inliers = errors_px < self.threshold_px
        return Decision(np.asarray(R, float), np.asarray(t, float), inliers, source, cost)


def _trusted(weights: np.ndarray) -> np.ndarray:
    """Indices of the matches of weight >= :data:`TRUSTED`, at least the :data:`MIN_TRUSTED`
    highest."""
    trusted = np.flatnonzero(weights >= TRUSTED)
    if len(trusted) >= MIN_TRUSTED:
        return trusted
    return np.argsort(-weights, kind="stable")[:MIN_TRUSTED]
