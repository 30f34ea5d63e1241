"""Sliding-window bundle adjustment over the last W keyframes.

The caller feeds keyframes (pose ``T_w_c`` and intrinsics), pixel matches between keyframe pairs
and the relative poses the solver measured, then calls :meth:`LocalBundleAdjuster.optimize` once
per new keyframe. Each window:

1. chains the window's matches into tracks (:mod:`epigraph_vo.ba.tracks`);
2. triangulates them with the current poses, keeping landmarks in front of every camera and with
   enough parallax; tracks solved in the previous window start from that solution instead;
   observations more than ``gate_px`` off under these initial values are dropped (gross outliers);
3. solves Huber projection factors + relative-pose factors (the monocular scale of the first
   windows) + a strong prior on the oldest kept keyframe, and once the window is full on the
   second-oldest too (``anchor_keyframes``; they are effectively fixed, so the landmarks carry
   the scale on: this is how the window slides, no marginalization) with ``max_iterations`` of
   Levenberg-Marquardt: few, since each keyframe is solved again in the next W - 1 windows,
   each starting where the last one stopped;
4. rejects observations beyond ``reproj_outlier_px`` and keeps them out of later windows. The
   next window starts from this solution without them, which amortizes the re-solve that
   ``resolve_after_rejection`` would otherwise run at once.

Degenerate windows (too few keyframes or landmarks, no parallax, a gtsam failure) are skipped
with a log line and the poses left as they were; :meth:`optimize` never raises on geometry.
"""
from __future__ import annotations

import logging
import time
from collections import OrderedDict

import numpy as np

from epigraph_vo.ba.factors import RelativePoseFactor, build_graph, extract, solve
from epigraph_vo.ba.memory import PointMemory
from epigraph_vo.ba.result import BAResult
from epigraph_vo.ba.tracks import PairMatches, Tracks, build_tracks, node_codes
from epigraph_vo.ba.triangulation import (observation_depths, reprojection_errors,
                                          triangulate_tracks)
from epigraph_vo.geometry.se3 import invert
from epigraph_vo.timing import ms_since

logger = logging.getLogger(__name__)


class LocalBundleAdjuster:
    """Keyframe poses, matches and relative poses of the last ``window`` keyframes, and their BA.

    Poses are ``T_w_c`` ``[4, 4]`` (camera-to-world, camera z forward); pixels ``(u, v)``; relative
    poses ``T_rel = inv(T_w_i) @ T_w_j`` (``CONVENTIONS.md``). Not thread-safe: call it from one
    thread (a BA worker) at a time.
    """

    def __init__(self, settings):
        """settings: the config's ``ba`` section (a ``BAConfig``, checked when it was built)."""
        self.settings = settings
        self.default_rot_sigma = np.radians(settings.default_rot_sigma_deg)
        self._poses: OrderedDict[int, np.ndarray] = OrderedDict()  # window order, oldest first
        self._K: dict[int, np.ndarray] = {}
        self._matches: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self._relative: dict[tuple[int, int], tuple[np.ndarray, np.ndarray | None]] = {}
        self._blocked: dict[int, set[int]] = {}  # kf id -> pixel cells rejected as outliers
        self._memory = PointMemory()  # the last window's solved points, initial values
        self._solved: set[int] = set()  # keyframes some window has solved (anchor candidates)
        _import_solvers()

    # -- feeding the window -------------------------------------------------------------------

    @property
    def keyframes(self) -> list[int]:
        """Keyframe ids in the window, oldest first."""
        return list(self._poses)

    def pose(self, kf_id: int) -> np.ndarray:
        """Current (refined where solved) ``T_w_c`` of a keyframe in the window."""
        return self._poses[kf_id].copy()

    def add_keyframe(self, kf_id: int, T_w_c: np.ndarray, K: np.ndarray) -> None:
        """Append a keyframe; the oldest leaves the window once it holds more than ``window``.

        Chain ``T_w_c`` from the refined pose of the previous keyframe (:meth:`pose`), so the
        window starts from the refined trajectory.
        """
        self._poses[kf_id] = np.array(T_w_c, dtype=float).reshape(4, 4)
        self._K[kf_id] = np.array(K, dtype=float).reshape(3, 3)
        while len(self._poses) > self.settings.window:
            self._forget(next(iter(self._poses)))

    def set_pose(self, kf_id: int, T_w_c: np.ndarray) -> None:
        """Replace a keyframe's pose (e.g. after a relocalization)."""
        self._poses[kf_id] = np.array(T_w_c, dtype=float).reshape(4, 4)

    def add_matches(self, kf_i: int, kf_j: int, kpts_i: np.ndarray, kpts_j: np.ndarray) -> None:
        """Matched pixels ``[N, 2]`` between two keyframes in the window (inliers preferred)."""
        if kf_i not in self._poses or kf_j not in self._poses or kf_i == kf_j:
            logger.debug("BA: matches %s-%s ignored (not both in the window)", kf_i, kf_j)
            return
        self._matches[(kf_i, kf_j)] = (np.asarray(kpts_i, dtype=float).reshape(-1, 2),
                                       np.asarray(kpts_j, dtype=float).reshape(-1, 2))

    def add_relative_pose(self, kf_i: int, kf_j: int, T_rel: np.ndarray,
                          cov: np.ndarray | None = None) -> None:
        """A measured ``T_rel = inv(T_w_i) @ T_w_j`` (metric: it holds the window's scale).

        cov: ``[6, 6]`` ``(tx, ty, tz, rx, ry, rz)`` in m^2 and rad^2, in camera i's frame; None
        (or not positive definite) uses the default sigmas, the translation's relative to |t|.
        """
        if kf_i not in self._poses or kf_j not in self._poses or kf_i == kf_j:
            logger.debug("BA: relative pose %s-%s ignored (not both in the window)", kf_i, kf_j)
            return
        self._relative[(kf_i, kf_j)] = (np.array(T_rel, dtype=float).reshape(4, 4),
                                        None if cov is None else np.array(cov, dtype=float))

    # -- one window ---------------------------------------------------------------------------

    def optimize(self) -> BAResult:
        """Bundle-adjust the window; refined poses replace the stored ones and are returned."""
        start = time.perf_counter()
        result, graph, values = self._adjust()
        result.window_ms = ms_since(start)
        if result.ok:
            result.residual_ms, result.jacobian_ms = _profile(graph, values)
        else:
            logger.info("BA window %s skipped: %s", self.keyframes, result.skipped)
        return result

    def _adjust(self):
        """Steps 1-4 of the module docstring; returns ``(BAResult, graph, values)``."""
        ids = self.keyframes
        T = np.stack([self._poses[k] for k in ids]) if ids else np.zeros((0, 4, 4))
        K = np.stack([self._K[k] for k in ids]) if ids else np.zeros((0, 3, 3))
        why = _input_problem(T, K)
        if not why:
            tracks, points, n_total, why = self._initial_landmarks(ids, T, K)
        if why:
            return self._skip(why), None, None
        try:
            graph, values, T, points, tracks, iterations, initial = self._solve_and_reject(
                tracks, points, T, K, ids)
        except (RuntimeError, ValueError) as exc:  # gtsam's IndeterminantLinearSystem, ...
            return self._skip(f"gtsam: {(str(exc).strip().splitlines() or ['?'])[0]}"), None, None
        if graph is None:
            return self._skip(f"fewer than {self.settings.min_landmarks} landmarks after outlier "
                              f"rejection ({tracks.n_tracks})"), None, None
        final = float(graph.error(values))
        if not (np.isfinite(T).all() and np.isfinite(points).all() and np.isfinite(final)):
            return self._skip("non-finite solution"), None, None
        self._poses.update({k: T[v] for v, k in enumerate(ids)})
        self._solved.update(ids)
        self._memory.store(tracks, points, ids)
        result = BAResult(self._copy_poses(), tracks.n_tracks, len(tracks), n_total - len(tracks),
                          iterations=iterations, initial_error=initial, final_error=final)
        return result, graph, values

    def _initial_landmarks(self, ids: list[int], T: np.ndarray, K: np.ndarray):
        """Steps 1-2: ``(tracks, points, observations before the gate, why skipped or "")``."""
        tracks = build_tracks(self._pairs(ids), self.settings.track_cell_px, self._blocked_codes(ids))
        tracks, points, why = self._landmarks(tracks, T, K)
        if why:
            return tracks, points, 0, why
        n_total = len(tracks)
        tracks, points = self._gate(tracks, points, T, K)
        if tracks.n_tracks < self.settings.min_landmarks:
            why = (f"fewer than {self.settings.min_landmarks} landmarks within {self.settings.gate_px:g} px of "
                   f"the initial poses")
        return tracks, points, n_total, why

    def _solve_and_reject(self, tracks: Tracks, points: np.ndarray, T: np.ndarray,
                          K: np.ndarray, ids: list[int]):
        """Steps 3-4; ``graph`` is None when too few landmarks survive the rejection."""
        relative = self._relative_factors(ids)
        graph, values, T, points, iterations, initial = self._solve(tracks, points, T, K,
                                                                    relative)
        n_before = len(tracks)
        tracks, points = self._reject(tracks, points, T, K, ids)
        if tracks.n_tracks < self.settings.min_landmarks:
            return None, None, T, points, tracks, iterations, initial
        if len(tracks) < n_before and self.settings.resolve_after_rejection:
            graph, values, T, points, more, _ = self._solve(tracks, points, T, K, relative)
            iterations += more
        return graph, values, T, points, tracks, iterations, initial

    def _landmarks(self, tracks: Tracks, T: np.ndarray, K: np.ndarray):
        """Triangulated landmarks that pass cheirality and parallax, longest tracks first."""
        marks = triangulate_tracks(tracks, T, K)
        steep = marks.parallax_deg >= self.settings.min_parallax_deg
        usable = steep & marks.valid
        if tracks.n_tracks < self.settings.min_landmarks:
            return tracks, None, (f"fewer than {self.settings.min_landmarks} landmarks "
                                  f"({tracks.n_tracks} tracks)")
        if steep.sum() < self.settings.min_landmarks:
            return tracks, None, (f"no parallax: {int(steep.sum())} of {tracks.n_tracks} tracks "
                                  f"above {self.settings.min_parallax_deg:g} deg")
        if usable.sum() < self.settings.min_landmarks:
            return tracks, None, (f"fewer than {self.settings.min_landmarks} landmarks ({int(usable.sum())}"
                                  f" in front of the cameras from {tracks.n_tracks} tracks)")
        keep = _longest(tracks.lengths(), marks.parallax_deg, usable, self.settings.max_landmarks)
        tracks = tracks.select_tracks(keep)
        return tracks, self._warm_start(tracks, marks.points[keep], T), ""

    def _warm_start(self, tracks: Tracks, points: np.ndarray, T: np.ndarray) -> np.ndarray:
        """Points solved in the last window replace fresh triangulations where still in front."""
        recalled, found = self._memory.recall(tracks, self.keyframes)
        depth = observation_depths(np.where(found[:, None], recalled, points), tracks, invert(T))
        behind = np.bincount(tracks.track, weights=depth <= 0, minlength=tracks.n_tracks) > 0
        use = found & ~behind
        return np.where(use[:, None], recalled, points)

    def _solve(self, tracks: Tracks, points: np.ndarray, T: np.ndarray, K: np.ndarray,
               relative: list[RelativePoseFactor]):
        fixed = self._fixed_views(tracks, relative, len(T))
        graph, values = build_graph(tracks, points, T, K, relative, fixed, self.settings.pixel_sigma,
                                    self.settings.huber_k, self.settings.anchor_sigma)
        initial = float(graph.error(values))
        values, iterations = solve(graph, values, self.settings.max_iterations, self.settings.relative_error_tol)
        T, points = extract(values)
        return graph, values, T, points, iterations, initial

    def _gate(self, tracks: Tracks, points: np.ndarray, T: np.ndarray,
              K: np.ndarray) -> tuple[Tracks, np.ndarray]:
        """Drop gross outliers before solving: Huber would still let them slow LM down."""
        good = reprojection_errors(points, tracks, T, K) <= self.settings.gate_px
        if good.all():
            return tracks, points
        return tracks.select(good), points[tracks.surviving(good)]

    def _reject(self, tracks: Tracks, points: np.ndarray, T: np.ndarray, K: np.ndarray,
                ids: list[int]) -> tuple[Tracks, np.ndarray]:
        """Drop observations beyond the threshold (and landmarks left with one view)."""
        good = reprojection_errors(points, tracks, T, K) <= self.settings.reproj_outlier_px
        if good.all():
            return tracks, points
        for v, cell in zip(tracks.view[~good], tracks.cells[~good]):
            self._blocked.setdefault(ids[v], set()).add(int(cell))
        return tracks.select(good), points[tracks.surviving(good)]

    def _fixed_views(self, tracks: Tracks, relative: list[RelativePoseFactor],
                     n_views: int) -> list[int]:
        """The anchored oldest views, plus views with neither 3 observations nor a relative pose.

        One anchor leaves the window's scale to its relative poses (metric, from the solver).
        With ``anchor_keyframes=2`` a full window also freezes its second-oldest pose once an
        earlier window solved it, so the landmarks carry the scale on from the solved past (less
        drift under Sim(3) alignment; the metric scale is then the first windows' average).
        """
        ids = self.keyframes
        full = n_views >= self.settings.window
        anchors = [v for v in range(min(self.settings.anchor_keyframes, n_views - 1))
                   if v == 0 or (full and ids[v] in self._solved)]
        seen = np.bincount(tracks.view, minlength=n_views)
        linked = {r.view_i for r in relative} | {r.view_j for r in relative}
        loose = [v for v in range(1, n_views)
                 if v not in anchors and seen[v] < 3 and v not in linked]
        return anchors + loose

    # -- bookkeeping --------------------------------------------------------------------------

    def _pairs(self, ids: list[int]) -> list[PairMatches]:
        view = {k: v for v, k in enumerate(ids)}
        return [PairMatches(view[i], view[j], a, b) for (i, j), (a, b) in self._matches.items()]

    def _blocked_codes(self, ids: list[int]) -> np.ndarray:
        codes = [node_codes(v, np.fromiter(self._blocked[k], dtype=np.int64))
                 for v, k in enumerate(ids) if self._blocked.get(k)]
        return np.concatenate(codes) if codes else np.zeros(0, dtype=np.int64)

    def _relative_factors(self, ids: list[int]) -> list[RelativePoseFactor]:
        view = {k: v for v, k in enumerate(ids)}
        return [RelativePoseFactor(view[i], view[j], T_rel, self._covariance(T_rel, cov))
                for (i, j), (T_rel, cov) in self._relative.items()]

    def _covariance(self, T_rel: np.ndarray, cov: np.ndarray | None) -> np.ndarray:
        """The given covariance if positive definite, else the defaults; times the sigma scale²."""
        if cov is None or cov.shape != (6, 6) or np.linalg.eigvalsh(0.5 * (cov + cov.T)).min() <= 0:
            sigma_t = self.settings.default_trans_sigma_rel * max(np.linalg.norm(T_rel[:3, 3]), 1e-3)
            cov = np.diag([sigma_t ** 2] * 3 + [self.default_rot_sigma ** 2] * 3)
        return cov * self.settings.relative_pose_sigma ** 2

    def _forget(self, kf_id: int) -> None:
        del self._poses[kf_id]
        self._K.pop(kf_id, None)
        self._blocked.pop(kf_id, None)
        self._solved.discard(kf_id)
        self._matches = {p: m for p, m in self._matches.items() if kf_id not in p}
        self._relative = {p: r for p, r in self._relative.items() if kf_id not in p}

    def _copy_poses(self) -> dict[int, np.ndarray]:
        return {k: T.copy() for k, T in self._poses.items()}

    def _skip(self, why: str) -> BAResult:
        return BAResult(self._copy_poses(), skipped=why)


def _input_problem(T: np.ndarray, K: np.ndarray) -> str:
    """Why the window's inputs cannot be solved, or ``""``."""
    if len(T) < 2:
        return f"fewer than 2 keyframes in the window ({len(T)})"
    if not (np.isfinite(T).all() and np.isfinite(K).all()):
        return "non-finite keyframe pose or intrinsics"
    return ""


def _import_solvers() -> None:
    """Load gtsam and scipy's graph module now, so the first window is not billed ~0.5 s."""
    import gtsam  # noqa: F401
    import scipy.sparse.csgraph  # noqa: F401



def _longest(lengths: np.ndarray, parallax: np.ndarray, usable: np.ndarray, cap: int) -> np.ndarray:
    """``[n]`` bool: the ``cap`` usable tracks with most views (then most parallax)."""
    order = np.lexsort((-parallax, -lengths))
    order = order[usable[order]][:max(cap, 0)]
    keep = np.zeros(len(lengths), dtype=bool)
    keep[order] = True
    return keep


def _profile(graph, values) -> tuple[float, float]:
    """Milliseconds of one residual evaluation and one linearization (the paper's BA table)."""
    start = time.perf_counter()
    graph.error(values)
    mid = time.perf_counter()
    graph.linearize(values)
    return (mid - start) * 1e3, (time.perf_counter() - mid) * 1e3
