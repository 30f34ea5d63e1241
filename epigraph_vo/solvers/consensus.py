"""The network solver's consensus stage: a robust estimator over *all* matches, guided by the
network's per-match inlier weights, that cannot lose the classical solver's own answer.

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
4. every candidate is scored on all matches by one robust cost, the Geman-McClure cost of the
   Sampson errors at the kernel scale ``solver.refine_kernel_px`` (a smooth, bounded MSAC),
   each match weighing ``prior + (1 - prior) w_i`` (``solver.consensus_prior``; ``prior = 1``
   weighs every match alike and the network only proposes); the lowest cost wins;
5. the winner is refined on all matches under that same weighted cost
   (:func:`epigraph_vo.geometry.refine.refine_relative_pose`), and the refined pose stands where
   it costs no more;
6. the other candidates follow it, in the order of that cost, as the runners-up
   (``Decision.runners_up``), supported or not. Where the odometry's motion gates refuse the
   winner (a translation flipped at speed, a turn no car makes) and no other reference or
   guided rematch is believed, it takes the first runner-up they believe before it falls back
   on its motion model (``odometry.runners_up``). The support floor keeps the network from
   overruling a larger consensus; once that consensus is refused as motion, it is no floor.
7. the car's arc (:mod:`epigraph_vo.geometry.arc`): where the winner moves the camera farther
   off the optical axis than a car on the arc of its turn can (``odometry.max_arc_deviation_deg``,
   which with 90 turns this step off too), and the flow is wide enough to tell, the cheapest
   candidate *on* the arc wins instead, if it explains at least ``solver.arc_min_support`` of
   the winner's inliers. The pool then also holds the arc's own consensus (one yaw over every
   match, :func:`~epigraph_vo.geometry.arc.arc_hypothesis`, refined on its inliers). The
   winner stays a runner-up and is the decision's ``displaced``: the odometry tracks with it and
   tries the pose on the arc first among its runners-up, at its last resort. Repeated
   structure, or a truck alongside, gives a second coherent motion of more matches than the
   true one: the same rotation and a translation sideways. The classical solvers take it;
   the arc does not.

(A truncated-quadratic MSAC score at the inlier threshold and PoseLib's Cauchy refinement on all
matches were tried first: on a rendered tuning drive that was never trained on, they picked and
pulled poses 0.03-0.06 deg worse in median than PoseLib alone; the outliers' Cauchy tails bias a
refinement over all matches, and a 1 px truncation ranks poses within the noise arbitrarily.)

The classical solvers' poses are always among the candidates and are scored like the others, so
the stage's answer costs at most what each classical answer costs under the stage's score (with
``prior = 1`` a robust consensus criterion over every match, like the classical solver's own),
unless that answer is a motion no car makes (step 7).
With ``prior < 1`` the network may overrule a larger consensus only where the matches it trusts
support another pose clearly better (repeated structure at 90 % outliers outvotes the true
motion; the network's weights do not follow it).
"""
from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from epigraph_vo.geometry import mean_focal, normalize_points, rotation_angle_deg
from epigraph_vo.geometry.arc import MIN_FLOW_PX, arc_hypothesis, on_arc, reverses
from epigraph_vo.geometry.epipolar import sampson_residuals
from epigraph_vo.geometry.refine import geman_mcclure, refine_relative_pose
from epigraph_vo.geometry.se3 import skew
from epigraph_vo.timing import ms_since

CONSENSUS = ("poselib", "magsac", "both", "none")
MIN_TRUSTED = 16  # the guided run samples from at least this many of the highest weights
TRUSTED = 0.5  # weight from which the network trusts a match
ARC_MAX_YAW_DEG = 60.0  # the sharpest turn between two frames the arc tries, and a pose on it may make
ARC_THRESHOLD_FACTOR = 4.0  # the arc's consensus counts matches within this many thresholds: a
# real camera's pitch and roll on the road leave its true matches pixels off the one-yaw model


class Candidate(NamedTuple):
    """A pose ``X_2 = R X_1 + t`` (``|t| = 1``) proposed by ``source``."""

    source: str
    R: np.ndarray
    t: np.ndarray


class Decision(NamedTuple):
    """The stage's answer: the pose, its inliers ``[N]`` (Sampson error below the threshold),
    which candidate won (``source``, ``+refined`` where the refinement stood), and its cost;
    ``runners_up``: the other candidates as ``(candidate, inliers)``, lowest cost first (step 6);
    ``displaced``: where the car's arc replaced the winner (step 7), the winner's decision, the
    pose on the arc first among its runners-up."""

    R: np.ndarray
    t: np.ndarray
    inliers: np.ndarray
    source: str
    cost: float
    runners_up: tuple = ()
    displaced: "Decision | None" = None


def sampson_px(R, t, x1: np.ndarray, x2: np.ndarray, focal: float) -> np.ndarray:
    """``[N]`` absolute Sampson errors in pixels of pose ``(R, t)`` on normalized ``[N, 3]``."""
    t = np.asarray(t, float) / max(np.linalg.norm(t), 1e-300)
    return np.abs(sampson_residuals(skew(t) @ np.asarray(R, float), x1, x2)) * focal


class ConsensusStage:
    """method: :data:`CONSENSUS` but ``none`` (the caller skips the stage then); threshold_px, confidence: the classical
    solvers' (threshold_px also decides the inliers of the answer); max_iterations: PoseLib's
    cap and min_iterations its draws before the adaptive stop (those of the classical PoseLib
    solver, so its candidate is that solver's own answer); prior: the weight every match keeps
    in the score; kernel_px: the score's and the refinement's Geman-McClure scale; min_support:
    the share of the classical floor's inliers a candidate must explain to be chosen;
    arc_deviation_deg: the car's arc (step 7; >= 90: no arc), and arc_min_support: the share of
    the winner's inliers a pose on the arc must explain to replace it.
    ``solvers``: the classical solvers by name, run in that order by :meth:`classical`."""

    def __init__(self, method: str, threshold_px: float, confidence: float,
                 max_iterations: int, prior: float, kernel_px: float, min_iterations: int,
                 min_support: float, arc_deviation_deg: float = 90.0, arc_min_support: float = 1.0):
        from epigraph_vo.solvers.classical import MagsacSolver, PoselibSolver

        self.method, self.threshold_px, self.prior = method, float(threshold_px), float(prior)
        self.min_support = float(min_support)
        self.arc_deviation_deg, self.arc_min_support = float(arc_deviation_deg), float(arc_min_support)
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
        errors = {id(c): sampson_px(c.R, c.t, x1, x2, focal) for c in pool}
        need = self.min_support * self._floor_support(pool, errors, set(classical))
        ranked = self._ranked(pool, errors, w)
        scored = [(cost, c) for cost, c in ranked if self._explains(errors[id(c)], need)]
        if not scored:
            return None
        cost, best = scored[0]
        decision = self._refined(best, cost, errors[id(best)], x1, x2, w, focal, need)
        timing["select"] = ms_since(tic)
        if self._off_arc(decision, matches):
            tic = time.perf_counter()
            arc = self._arc_candidate(x1, x2, focal)
            if arc is not None:
                errors[id(arc)] = sampson_px(arc.R, arc.t, x1, x2, focal)
                ranked = self._ranked(pool + [arc], errors, w)
            chosen = self._on_arc(decision, ranked, errors)
            if chosen is not None:
                on, on_decision = chosen
                rest = self._runners_up(ranked, errors, best, on)
                displaced = decision._replace(runners_up=((on, on_decision.inliers), *rest))
                best, decision = on, on_decision._replace(displaced=displaced)
            timing["arc"] = ms_since(tic)
        return decision._replace(runners_up=self._runners_up(ranked, errors, best))

    def _runners_up(self, ranked: list, errors: dict, *chosen: Candidate) -> tuple:
        """``((candidate, inliers), ...)`` of ``ranked`` but the ``chosen``, in its order."""
        return tuple((c, errors[id(c)] < self.threshold_px) for _, c in ranked
                     if all(c is not x for x in chosen))

    def _ranked(self, pool: list, errors: dict, w: np.ndarray) -> list:
        """``[(cost, candidate)]`` of ``pool`` under the weighted robust cost, lowest first (ties:
        the order of ``pool``)."""
        s2 = self.kernel_px ** 2
        costs = [(geman_mcclure(errors[id(c)], w, s2), i) for i, c in enumerate(pool)]
        return [(cost, pool[i]) for cost, i in sorted(costs)]

    def _floor_support(self, pool, errors: dict, classical: set) -> int:
        """The most matches a classical candidate explains (Sampson error below the threshold)."""
        counts = [int((errors[id(c)] < self.threshold_px).sum()) for c in pool if c.source in classical]
        return max(counts, default=0)

    def _explains(self, errors_px: np.ndarray, need: float) -> bool:
        """Whether a pose explains (Sampson error below the threshold) at least ``need`` matches."""
        return int((errors_px < self.threshold_px).sum()) >= need

    def _refined(self, best: Candidate, cost: float, errors_px: np.ndarray, x1, x2, w, focal: float,
                 need: float) -> Decision:
        """Step 5: ``best`` (its Sampson errors ``errors_px``) refined under the weighted robust
        cost on every match, kept if no costlier and it still explains ``need`` matches."""
        R, t, source = best.R, best.t, best.source
        R2, t2 = refine_relative_pose([(R, t)], x1, x2, w, self.kernel_px / focal)
        if np.isfinite(R2).all() and np.isfinite(t2).all():
            errors2 = sampson_px(R2, t2, x1, x2, focal)
            cost2 = geman_mcclure(errors2, w, self.kernel_px ** 2)
            if cost2 <= cost and self._explains(errors2, need):
                R, t, cost, source, errors_px = R2, t2, cost2, f"{source}+refined", errors2
        inliers = errors_px < self.threshold_px
        return Decision(np.asarray(R, float), np.asarray(t, float), inliers, source, cost)

    def _off_arc(self, decision: Decision, matches) -> bool:
        """Step 7 applies: the car's arc is on, the winner's flow measures its translation's
        direction, and the winner is off the arc."""
        if self.arc_deviation_deg >= 90.0 or not decision.inliers.any():
            return False
        inl = decision.inliers
        flow = np.linalg.norm(matches.kpts1[inl] - matches.kpts0[inl], axis=1)
        return float(np.median(flow)) >= MIN_FLOW_PX and not on_arc(decision.R, decision.t,
                                                                     self.arc_deviation_deg)

    def _on_arc(self, winner: Decision, ranked: list, errors: dict):
        """Step 7: ``(candidate, Decision)`` of the cheapest candidate of ``ranked`` on the arc
        that explains at least ``arc_min_support`` of the winner's inliers; None where there is
        none. Not refined on every match: the larger wrong consensus is near, and a refinement
        under the weighted cost slides into it (a highway pair 0.5 s apart: the arc's pose 0.26
        deg off, refined 8.4 deg, still on the arc). Each candidate was refined on its own
        inliers already (LO-RANSAC; the arc's, :meth:`_arc_candidate`)."""
        need = self.arc_min_support * int(winner.inliers.sum())
        on = [(cost, c) for cost, c in ranked if on_arc(c.R, c.t, self.arc_deviation_deg)
              and rotation_angle_deg(c.R) <= ARC_MAX_YAW_DEG and self._explains(errors[id(c)], need)]
        if not on:
            return None
        cost, best = on[0]
        return best, Decision(np.asarray(best.R, float), np.asarray(best.t, float),
                              errors[id(best)] < self.threshold_px, f"{best.source} on the arc", cost)

    def _arc_candidate(self, x1, x2, focal: float) -> Candidate | None:
        """The arc's consensus over every match, refined as a full pose on its inliers, moving
        forward; None where fewer than five matches fit it. Forward, not by cheirality: a pose
        of far points triangulates about as many of them behind the cameras as in front (on the
        tuning pairs 1 s apart the arc's pose went backwards on 137 against 85), and a car that
        reverses along its arc is on the arc already, so this step never runs for it."""
        R, t, fit = arc_hypothesis(x1, x2, focal, ARC_THRESHOLD_FACTOR * self.threshold_px,
                                   ARC_MAX_YAW_DEG)
        if fit.sum() < 5:
            return None
        R, t = refine_relative_pose([(R, t)], x1, x2, fit.astype(float), self.kernel_px / focal)
        return Candidate("arc", R, -t if reverses(R, t) else t)


def _trusted(weights: np.ndarray) -> np.ndarray:
    """Indices of the matches of weight >= :data:`TRUSTED`, at least the :data:`MIN_TRUSTED`
    highest."""
    trusted = np.flatnonzero(weights >= TRUSTED)
    if len(trusted) >= MIN_TRUSTED:
        return trusted
    return np.argsort(-weights, kind="stable")[:MIN_TRUSTED]
