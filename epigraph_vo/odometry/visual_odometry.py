"""Monocular visual odometry: match each frame to the newest keyframe, solve the relative pose, chain.

One class, one verb (``process``), as KISS-ICP's ``register_frame``. The steps of ``_track``:

1. match the frame against the newest keyframe (features cached per frame by the matcher);
2. solve the relative pose (classical solver or the graph network, same interface);
3. give the translation its metric length (the scale policy);
4. chain it: ``T_odom_cam = T_odom_kf @ T_rel``;
5. decide whether the frame becomes a keyframe.

A frame the newest keyframe cannot be tracked against (too wide a baseline: a sharp turn, a
long step at speed) is retried against the previous frame, the closest view there is; where that
succeeds the frame becomes a keyframe, and the message says so. Where that fails too, the frame
is matched once more along the epipolar lines of the motion constant velocity predicts
(``odometry.guided_retry``), and the pair goes through the same solver and gates; where the
solver's pose is refused there, and a pose was refused as a motion no car makes, the solver's
runners-up go through the gates, those of the plain matches first (``odometry.runners_up``:
the network's other consensus candidates); where none is believed, the predicted motion refined
on the guided matches goes through them (``odometry.guided_from_prediction``,
:mod:`epigraph_vo.odometry.motion_model`; with a matcher that has no guided search, on its plain
matches).

Tracking loss (too few matches or inliers, a failed solve, NaN, a rotation faster than
``odometry.max_rotation_dps`` or than ``odometry.max_lateral_accel_mps2`` allows at the speed,
since the keyframe or, where the keyframe is older, since the last frame (a pose against an old
keyframe can pass over the longer time and still imply a turn from the last frame no car makes), a
step off the arc of its turn by more than ``odometry.max_arc_deviation_deg``, a step backwards at
more than ``odometry.max_reverse_mps``, a bad image, an internal error) never raises: the pose is
a constant-velocity prediction, the covariance is made large and the estimate is flagged
``lost``. Where the frame's image is usable it becomes the keyframe the next frame is tracked
against; otherwise the next usable frame re-initializes the keyframe there.

Time is the frames' capture stamps, which must increase:

- a frame whose stamp is not after the last one (stale, a duplicate, or not a number) is dropped
  (``process`` returns None, a throttled warning says why) and changes nothing, so no estimate is
  ever older than the one before it;
- a jump back by more than ``odometry.max_gap_s`` that the next frame confirms (it follows the
  jump within ``max_gap_s`` and is still before the last frame) is another stream: a looped or
  restarted bag, a simulator reset. The core resets as ``~/reset`` does and the confirming frame
  starts a new trajectory at the origin, flagged ``restarted`` (the frame that jumped is dropped).
  A single old frame is only stale;
- a gap longer than ``odometry.max_gap_s`` is a break: nothing is extrapolated over it (no
  constant-velocity prediction, no speed times the gap). The frame after it keeps the last pose,
  is flagged ``lost`` with the lost covariance, and starts a new keyframe there, so tracking
  resumes on the next frame with the measured scale.

Two-stage operation: ``prefetch(next_frame)`` describes the next frame (the matcher's per-frame
step, most of the frame's cost) on a second thread while ``process`` solves the current one;
:func:`overlapped` does that over a sequence. The features depend on the image alone, so the
estimates are the same with or without it, only sooner.
"""
from __future__ import annotations

import logging
import threading
import time
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Iterable, Iterator

import numpy as np

from epigraph_vo.geometry import (essential_from_relative_pose, invert, make_pose,
                                  rotation_angle_deg, so3_exp, so3_log)
from epigraph_vo.geometry.arc import MIN_FLOW_PX, off_axis_deg, on_arc, reverses
from epigraph_vo.odometry.estimate import OdometryEstimate
from epigraph_vo.odometry.keyframes import Keyframe, KeyframeBuffer, KeyframePolicy
from epigraph_vo.odometry.local_mapping import KeyframeEvent, LocalMapper, apply_refinement
from epigraph_vo.odometry.motion_model import pose_from_prediction
from epigraph_vo.odometry.road_alignment import RoadPitch
from epigraph_vo.odometry.scale import ScalePolicy
from epigraph_vo.throttle import ThrottledWarnings, exception_kind
from epigraph_vo.timing import ms_since

log = logging.getLogger(__name__)

STATIONARY_FLOW_PX = 0.5  # below this median flow the camera is taken to be standing still
PREFETCHED = 2  # prefetched frames kept: the one about to be processed and the one after it


class TrackingLost(Exception):
    """Internal: why a frame could not be tracked (turned into a lost estimate, never raised out);
    ``matches``: the pair's, where the solver's pose on them was refused (None: not solved);
    ``motion``: a pose was refused as a motion a car does not make (a turn, a step off its arc,
    reversing at speed), not for want of inliers; ``estimate``: the refused pose (its
    ``runners_up`` are the solver's next poses on ``matches``)."""

    def __init__(self, why: str, matches=None, motion: bool = False, estimate=None):
        super().__init__(why)
        self.matches, self.motion, self.estimate = matches, motion, estimate
        self.runners_up_tried = False

    @property
    def runners_up_left(self) -> bool:
        """A pose refused as motion whose runners-up have not been tried yet."""
        return self.motion and self.estimate is not None and not self.runners_up_tried


class VisualOdometry:
    """``process(frame) -> OdometryEstimate`` for frames with ``.stamp`` (s), ``.image``
    (``[H, W]`` uint8) and ``.K`` (``[3, 3]``), in capture order.

    With ``config.ba.enabled`` each new keyframe goes to a :class:`LocalMapper` (synchronous unless
    one is passed in, as the node does with an asynchronous one); its refined keyframe poses are
    applied at the start of the next frame. ``keyframe_poses`` (kept when ``record_keyframes``)
    maps every keyframe id to its latest pose, for the final, refined trajectory of a replay.
    """

    def __init__(self, config, matcher=None, solver=None, mapper: LocalMapper | None = None,
                 record_keyframes: bool = False):
        from epigraph_vo.matching import make_matcher
        from epigraph_vo.solvers import make_solver

        odo = config.odometry
        self.config = config
        # the cheap parts first: a bad value fails before a model is loaded
        self._road_pitch = RoadPitch()  # the camera's pitch over the road, for road_direct
        self.scale = ScalePolicy(odo.scale_policy, odo.speed_prior_mps, odo.camera_height_m,
                                 odo.speed_accel_mps2, odo.speed_accel_time_s)
        self.keyframes = KeyframeBuffer(odo.keyframe_buffer)
        self.policy = KeyframePolicy(odo.kf_min_parallax_px, odo.kf_min_inlier_ratio, odo.kf_max_gap)
        self.matcher = matcher if matcher is not None else make_matcher(config.matcher)
        self.solver = solver if solver is not None else make_solver(config)
        if mapper is None and config.ba.enabled:
            mapper = LocalMapper(config.ba, asynchronous=False)
        self.mapper = mapper
        self.record_keyframes = record_keyframes
        self.keyframe_poses: dict[int, np.ndarray] = {}
        self._warnings = ThrottledWarnings(log)
        self._describer: ThreadPoolExecutor | None = None  # prefetch's thread, started on first use
        # (frame, its description) of the newest prefetches: the next frame's is asked for before
        # the current one is processed, so two are pending at a time
        self._prefetched: deque[tuple[object, Future]] = deque(maxlen=PREFETCHED)
        self._prefetch_lock = threading.Lock()  # a node may prefetch from its callback thread
        self.reset()

    def reset(self) -> None:
        """Forget all state: the next frame starts a new trajectory at the identity."""
        self.keyframes.clear()
        self.matcher.clear()
        self.scale.reset()
        self._road_pitch.clear()
        self._frame_id = 0
        self._last_stamp: float | None = None
        self._jumped_to: float | None = None  # the stamp of a frame that jumped back, until confirmed
        self._last_T = np.eye(4)
        self._last_cov = np.zeros((6, 6))
        self._velocity: tuple[np.ndarray, float] | None = None  # (T_delta, dt) of the last good step
        self._previous: Keyframe | None = None  # the last tracked frame, for the retry
        self.keyframe_poses.clear()
        with self._prefetch_lock:
            self._prefetched.clear()  # a pending description finishes unused

    # -- public --------------------------------------------------------------------------------

    def warm_up(self) -> None:
        """One match and one solve on a synthetic textured pair, touching no state: the lazy
        imports and first-call set-up (torch, kernels) are paid here, not on the first frame
        (the node calls it when it is configured)."""
        import cv2

        rng = np.random.default_rng(0)
        texture = cv2.GaussianBlur(rng.integers(0, 256, (192, 256), dtype=np.uint8), (5, 5), 0)
        K = np.array([[200.0, 0.0, 128.0], [0.0, 200.0, 96.0], [0.0, 0.0, 1.0]])
        matches = self.matcher.match(texture, np.roll(texture, 3, axis=1))
        if len(matches) >= 8:
            self.solver.solve(matches, K, K)

    def prefetch(self, frame) -> None:
        """Start describing ``frame`` (the frame after the one about to be processed) on a
        second thread; when ``process(frame)`` comes, it takes those features instead of
        describing the frame itself. Only the newest two prefetched frames are kept. May be
        called from another thread than ``process`` (a node's image callback)."""
        with self._prefetch_lock:
            if self._describer is None:
                self._describer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vo_describe")
            if len(self._prefetched) == self._prefetched.maxlen:  # a node's `latest` skipped it
                self._prefetched[0][1].cancel()  # not described at all where it has not started
            self._prefetched.append((frame, self._describer.submit(_describe, self.matcher, frame)))

    def close(self) -> None:
        """Stop the prefetch thread (waits for a description in progress)."""
        with self._prefetch_lock:
            describer, self._describer = self._describer, None
            self._prefetched.clear()
        if describer is not None:
            describer.shutdown(wait=True)

    def process(self, frame) -> OdometryEstimate | None:
        """Estimate the pose at ``frame``; None when its stamp is not after the last frame's (the
        frame is dropped). Never raises."""
        t0 = time.perf_counter()
        stamp = _stamp_of(frame)
        jump = self._jump_back(stamp)
        if jump is not None:
            self.reset()
            log.warning("odometry: stamps jumped back %.3f s (a bag looped or restarted?): another stream; "
                        "a new trajectory starts at the origin", jump)
        elif not self._in_order(stamp):
            return None
        self._frame_id += 1
        gap = stamp - self._last_stamp if self._last_stamp is not None else 0.0
        broken = gap > self.config.odometry.max_gap_s
        if broken:
            self._break()
        refined: dict[int, np.ndarray] = {}
        usable = None  # the frame's (image, K) once they have passed their checks
        waited = None  # ms spent waiting for the features described ahead (odometry.overlap)
        try:
            refined = self._apply_refinements()
            image, K = _checked_image_and_K(frame)
            usable = (image, K)
            waited = self._adopt_prefetched(frame)
            if self.keyframes.newest is None:
                est = self._initialize(stamp, image, K)
            else:
                est = self._track(stamp, image, K)
        except TrackingLost as why:
            est = self._lost(stamp, str(why), usable)
        except Exception as exc:  # noqa: BLE001 - a robot must keep its odometry running
            self._warnings.warning(exception_kind("odometry", exc), "odometry: unexpected "
                                   f"{type(exc).__name__}: {exc}; predicting with constant velocity",
                                   exc_info=True)
            est = self._lost(stamp, f"internal error: {type(exc).__name__}: {exc}")
        if broken:
            self._flag_break(est, gap)
        if jump is not None:
            est.restarted = True
            est.message = f"stamps jumped back {jump:.3f} s: a new trajectory starts here"
        est.frame_id, est.refined_keyframes = self._frame_id, refined
        if waited is not None:  # only frames described ahead have it
            est.timing_ms["prefetch_wait"] = waited
        est.timing_ms["total"] = ms_since(t0)
        return est

    # -- steps ---------------------------------------------------------------------------------

    def _initialize(self, stamp: float, image: np.ndarray, K: np.ndarray) -> OdometryEstimate:
        """First frame, or the first usable frame after a loss: a keyframe at the current pose."""
        T = self._predict(stamp) if self._last_stamp is not None else self._last_T
        self._start_keyframe(stamp, image, K, T)
        delta = invert(self._last_T) @ T
        self._remember(stamp, T, self._last_cov, None)
        unknown = np.eye(6) * self.config.odometry.lost_sigma ** 2
        return OdometryEstimate(stamp, T.copy(), self._last_cov.copy(), delta, unknown,
                                is_keyframe=True, message="keyframe initialized",
                                keyframe_id=self._frame_id, T_kf_cam=np.eye(4), kf_covariance=np.zeros((6, 6)))

    def _track(self, stamp: float, image: np.ndarray, K: np.ndarray) -> OdometryEstimate:
        """Track against the newest keyframe; where that is lost, against the previous frame;
        where that is lost too, against the nearer of the two again, with matches guided by the
        predicted motion (``odometry.guided_retry``), and from that motion where the solver's
        pose is refused (``odometry.guided_from_prediction``; with a matcher that cannot guide,
        on the plain matches)."""
        kf, previous = self.keyframes.newest, self._previous
        try:
            return self._track_against(kf, stamp, image, K, via="keyframe")
        except TrackingLost as why:
            failures, refused = [str(why)], why  # refused: the last try, against the reference below
        if previous is not None and previous.frame_id != kf.frame_id:
            try:
                est = self._track_against(previous, stamp, image, K, retry=True, via="previous frame")
                est.message = f"retried on the previous frame {previous.frame_id} ({failures[0]})"
                return est
            except TrackingLost as again:
                failures.append(f"on the previous frame too: {again}")
                refused = again
        reference = previous if previous is not None else kf
        odo = self.config.odometry
        prediction = self._predicted_motion(reference, stamp) if odo.guided_retry else None
        if prediction is not None:
            F = np.linalg.inv(K).T @ essential_from_relative_pose(prediction) @ np.linalg.inv(reference.K)
            matches = self.matcher.match_frames_guided(reference.frame_id, reference.image, self._frame_id,
                                                       image, F, odo.guided_band_px)
            refine = prediction if odo.guided_from_prediction else None
            if matches is not None:
                how, failed, again_refused = ("matched again along the predicted motion's epipolar lines",
                                              "with matches guided by the predicted motion too", None)
            elif refine is not None:  # no guided search: refine on the plain matches, whose pose was refused
                matches, again_refused = refused.matches, refused
                how, failed = "the predicted motion against the plain matches", "from the predicted motion too"
            if matches is not None:
                try:
                    est = self._track_against(reference, stamp, image, K, retry=reference is not kf,
                                              matches=matches, prediction=refine, refused=again_refused,
                                              last_resort=True, earlier=refused, via="guided")
                    est.message = f"{how}, on frame {reference.frame_id}{est.message} ({'; '.join(failures)})"
                    return est
                except TrackingLost as again:
                    failures.append(f"{failed}: {again}")
        if odo.runners_up and refused.runners_up_left:
            try:  # no guided retry reached the runners-up: they are the last resort
                est = self._track_against(reference, stamp, image, K, retry=reference is not kf,
                                          matches=refused.matches, refused=refused, last_resort=True)
                est.message = f"on frame {reference.frame_id}{est.message} ({'; '.join(failures)})"
                return est
            except TrackingLost:
                pass
        raise TrackingLost("; ".join(failures))

    def _predicted_motion(self, ref: Keyframe, stamp: float) -> np.ndarray | None:
        """This camera in ``ref``'s as constant velocity predicts it; None without a prediction
        (no good step yet, or standing still)."""
        if self._velocity is None:
            return None
        T_rel = invert(ref.T_odom_cam) @ self._predict(stamp)
        return None if np.linalg.norm(T_rel[:3, 3]) < 1e-9 else T_rel

    def _track_against(self, kf: Keyframe, stamp: float, image: np.ndarray, K: np.ndarray,
                       retry: bool = False, matches=None, prediction: np.ndarray | None = None,
                       refused: TrackingLost | None = None, last_resort: bool = False,
                       earlier: TrackingLost | None = None, via: str = "keyframe") -> OdometryEstimate:
        """Steps 1-5 against reference ``kf``; ``retry``: ``kf`` is the previous frame, not a
        keyframe, and this frame becomes one (the mapper restarts there); ``matches``: the pair's,
        where they were found otherwise (guided) than by the matcher's plain search, or already
        (``refused``: why the solver's pose on them was not believed; the solver does not run
        again); ``prediction``: the predicted motion (this camera in ``kf``'s), refined on the
        matches where the solver's pose is not believed (``odometry.guided_from_prediction``);
        ``last_resort``: no other reference or match set follows, so where the solver's pose is
        refused as motion, the runners-up of the pose on the plain matches against the same
        ``kf`` (``earlier``'s, or ``refused``'s) are tried first (``odometry.runners_up``); not
        those of guided matches, which were chosen along the prediction; ``via``: the estimate's
        ``tracked_by`` where the solver's own pose is believed."""
        odo = self.config.odometry
        timing: dict[str, float] = {}

        t0 = time.perf_counter()
        if matches is None:
            matches = self.matcher.match_frames(kf.frame_id, kf.image, self._frame_id, image)
        timing["matching"] = ms_since(t0)
        if len(matches) < odo.min_matches:
            raise TrackingLost(f"{len(matches)} matches < odometry.min_matches={odo.min_matches}")

        dt = max(stamp - kf.stamp, 0.0)
        note, why = "", refused
        if why is None:
            estimate = self.solver.solve_pair(matches, kf.K, K, kf.image, image)
            estimate = estimate.displaced or estimate  # the car's arc: a last resort here
            timing.update(estimate.timing_ms)
            try:
                believed = self._believe(estimate, matches, kf, stamp)
            except TrackingLost as refusal:
                refusal.matches, refusal.estimate, why = matches, estimate, refusal
        if why is not None and last_resort and odo.runners_up:
            # the plain matches' (earlier's, or the refused pose's passed in), not the guided ones':
            # those were chosen along the predicted motion, which its own refinement then serves
            found = self._believed_runner_up([r for r in (earlier, refused) if r is not None], kf, stamp)
            if found is not None:
                estimate, believed, matches, refusal = found
                n_first = int(np.count_nonzero(refusal.estimate.inliers))
                note = (f", the solver's runner-up {estimate.message.removeprefix('consensus: ')} on the "
                        f"first matches ({believed[0]} inliers; its pose, {n_first} inliers: {refusal}"
                        + (f"; the pose on these matches: {why})" if why is not refusal else ")"))
                why, via = None, "runner-up"
        if why is not None:
            if prediction is None:
                raise TrackingLost(str(why), matches, why.motion, why.estimate) from None
            estimate = pose_from_prediction(matches, kf.K, K, prediction, self.config.solver.threshold_px)
            try:
                believed = self._believe(estimate, matches, kf, stamp)
            except TrackingLost as again:
                raise TrackingLost(f"{why}; the predicted motion refined: {again}") from None
            note, via = f", the predicted motion refined on them ({why})", "predicted motion"
        n_inliers, inl, parallax = believed
        if parallax >= MIN_FLOW_PX:
            self._road_pitch.add(estimate.R, estimate.t)
        length = 0.0 if parallax < STATIONARY_FLOW_PX else self._length(matches, inl, kf.K, K, estimate, dt,
                                                                         stamp, kf.landmarks, (kf.image, image))
        T_rel = relative_pose_with_length(estimate.R, estimate.t, length)
        T = kf.T_odom_cam @ T_rel
        cov = kf.covariance + self._step_covariance(kf.T_odom_cam, length, n_inliers)
        delta = invert(self._last_T) @ T

        rel_cov = self._step_covariance(np.eye(4), length, n_inliers)
        is_kf = retry or self.policy.is_keyframe(parallax, n_inliers, kf.n_inliers,
                                                 self._frame_id - kf.frame_id)
        current = Keyframe(self._frame_id, stamp, image, K, T, cov, n_inliers)
        if is_kf and length > 0 and self._uses_landmarks():
            current.landmarks = _landmarks(matches.kpts0[inl], matches.kpts1[inl], kf.K, K, estimate, length)
        if is_kf:
            self._add_keyframe(current)
            if self.mapper is not None and retry:  # no keyframe pair to bundle-adjust: restart
                self.mapper.start(self._frame_id, T, K)
            elif self.mapper is not None:
                self.mapper.submit(KeyframeEvent(kf.frame_id, self._frame_id, K, T_rel, rel_cov,
                                                 matches.kpts0[inl], matches.kpts1[inl]))
        self._previous = current
        self._remember(stamp, T, cov, delta)
        delta_cov = self._step_covariance(np.eye(4), float(np.linalg.norm(delta[:3, 3])), n_inliers)
        return OdometryEstimate(stamp, T, cov, delta, delta_cov, is_keyframe=is_kf, n_matches=len(matches),
                                n_inliers=n_inliers, n_nodes=estimate.n_nodes, timing_ms=timing, message=note,
                                keyframe_id=kf.frame_id, T_kf_cam=T_rel, kf_covariance=rel_cov, tracked_by=via)

    def _believed_runner_up(self, refusals: list, kf: Keyframe, stamp: float):
        """``(runner-up, _believe's answer, its matches, the refusal)``: the first runner-up
        (``estimate.runners_up``, best first) of the poses refused as motion, in the order of
        ``refusals``, that the gates believe; None where none is."""
        for refusal in refusals:
            if not refusal.runners_up_left:
                continue
            refusal.runners_up_tried = True
            for runner_up in refusal.estimate.runners_up:
                try:
                    return runner_up, self._believe(runner_up, refusal.matches, kf, stamp), refusal.matches, refusal
                except TrackingLost:
                    continue
        return None

    def _believe(self, estimate, matches, kf: Keyframe, stamp: float) -> tuple[int, np.ndarray | slice, float]:
        """``(inliers, their mask, median inlier flow px)`` of a pose (this camera at ``stamp``
        against ``kf``) a car can have made since ``kf`` and since the last frame; raises
        :class:`TrackingLost` with the gate that refuses it."""
        dt = max(stamp - kf.stamp, 0.0)
        odo = self.config.odometry
        n_inliers = int(np.count_nonzero(estimate.inliers))
        if not estimate.ok:
            raise TrackingLost(f"solver failed: {estimate.message}")
        if n_inliers < odo.min_inliers:
            raise TrackingLost(f"{n_inliers} inliers < odometry.min_inliers={odo.min_inliers}")
        if not (np.all(np.isfinite(estimate.R)) and np.all(np.isfinite(estimate.t))):
            raise TrackingLost("solver returned a non-finite pose")
        turned = float(rotation_angle_deg(estimate.R))
        self._hold_turn_rate(turned, dt, "")
        since_last = self._turn_since_last(estimate.R, kf, stamp)
        if since_last is not None:  # the keyframe is older: the step from the last frame too
            self._hold_turn_rate(*since_last, " since the last frame")
        inl = estimate.inliers.astype(bool) if len(estimate.inliers) == len(matches) else slice(None)
        parallax = float(np.median(np.linalg.norm(matches.kpts1[inl] - matches.kpts0[inl], axis=1)))
        if parallax >= MIN_FLOW_PX:  # t's direction is measured: hold it to the arc, the road along it
            if not on_arc(estimate.R, estimate.t, odo.max_arc_deviation_deg):
                off_axis = off_axis_deg(estimate.R, estimate.t)
                raise TrackingLost(f"moved {off_axis:.0f} deg off the optical axis, turning {turned:.1f} deg: "
                                   f"beyond odometry.max_arc_deviation_deg={odo.max_arc_deviation_deg:g} "
                                   f"of the arc", motion=True)
            speed = self.scale.speed  # before this pair's measurement
            if reverses(estimate.R, estimate.t) and self.scale.measured and speed > odo.max_reverse_mps:
                raise TrackingLost(f"moved backwards at {speed:.1f} m/s, faster than "
                                   f"odometry.max_reverse_mps={odo.max_reverse_mps:g}: a car stops before it reverses",
                                   motion=True)
        return n_inliers, inl, parallax

    def _hold_turn_rate(self, turned: float, dt: float, since: str) -> None:
        """Raise :class:`TrackingLost` where ``turned`` deg in ``dt`` s is faster than
        ``odometry.max_rotation_dps``, or sharper than ``odometry.max_lateral_accel_mps2`` allows
        at the speed."""
        odo = self.config.odometry
        if turned > odo.max_rotation_dps * dt:
            raise TrackingLost(f"{turned:.1f} deg in {dt:.2f} s{since} is faster than "
                               f"odometry.max_rotation_dps={odo.max_rotation_dps:g}", motion=True)
        speed = self.scale.speed  # before this pair's measurement
        if speed > 0 and turned > np.degrees(odo.max_lateral_accel_mps2 / speed) * dt:
            raise TrackingLost(f"{turned:.1f} deg in {dt:.2f} s{since} at {speed:.1f} m/s is a sharper turn "
                               f"than odometry.max_lateral_accel_mps2={odo.max_lateral_accel_mps2:g} allows",
                               motion=True)

    def _turn_since_last(self, R: np.ndarray, kf: Keyframe, stamp: float) -> tuple[float, float] | None:
        """``(deg, s)``: the rotation from the last frame's camera to this one, which a pose
        ``X_cam = R X_kf + t`` against ``kf`` implies, and the time between them; None where the
        last frame is the keyframe itself (or none came after it)."""
        if self._last_stamp is None or self._last_stamp <= kf.stamp or stamp <= self._last_stamp:
            return None
        R_kf_last = (invert(kf.T_odom_cam) @ self._last_T)[:3, :3]
        return float(rotation_angle_deg(R_kf_last.T @ np.asarray(R).T)), stamp - self._last_stamp

    def _lost(self, stamp: float, why: str, usable: tuple[np.ndarray, np.ndarray] | None = None) -> OdometryEstimate:
        """Constant-velocity prediction, a large covariance, and a keyframe re-initialization:
        on this frame where its image is ``usable`` (its pair failed, not the frame), so the next
        frame's motion is measured against it and only this one's is predicted; otherwise on the
        next usable frame, whose pose is predicted too."""
        T = self._predict(stamp)
        delta = invert(self._last_T) @ T
        odo = self.config.odometry
        # keep the internal uncertainty growing by one nominal step; report the large one
        step = np.linalg.norm(delta[:3, 3])
        self._remember(stamp, T, self._last_cov + self._step_covariance(T, step, odo.min_inliers), None)
        self.keyframes.clear()
        self._previous = None
        cov = np.eye(6) * odo.lost_sigma ** 2
        log.debug("odometry: tracking lost at %.3f: %s", stamp, why)
        if usable is None:
            return OdometryEstimate(stamp, T, cov, delta, cov.copy(), lost=True, message=why, tracked_by="lost")
        self._start_keyframe(stamp, *usable, T)
        return OdometryEstimate(stamp, T, cov, delta, cov.copy(), lost=True, is_keyframe=True,
                                message=f"{why}; tracking restarts on this frame", tracked_by="lost",
                                keyframe_id=self._frame_id, T_kf_cam=np.eye(4), kf_covariance=np.zeros((6, 6)))

    # -- helpers -------------------------------------------------------------------------------

    def _length(self, matches, inl, K0, K1, estimate, dt: float, stamp: float,
                landmarks: tuple[np.ndarray, np.ndarray] | None = None,
                images: tuple[np.ndarray, np.ndarray] | None = None) -> float:
        """Metric length of the step (the scale policy), with the road height where it is asked for
        (from the matched road and, per ``odometry.road_direct``, from the two ``images``
        aligned), and where the road gives none, the length the keyframe's ``landmarks`` give."""
        height = relative = None
        if self.scale.policy == "ground_plane":
            from epigraph_vo.geometry import normalize_points
            from epigraph_vo.geometry.camera import mean_focal
            from epigraph_vo.odometry.landmark_scale import relative_length
            from epigraph_vo.odometry.road_plane import ground_height_unit

            odo = self.config.odometry
            x1 = normalize_points(matches.kpts0[inl], K0)
            x2 = normalize_points(matches.kpts1[inl], K1)

            def matched():
                return ground_height_unit(x1, x2, estimate.R, estimate.t, rng=np.random.default_rng(self._frame_id),
                                          method=odo.ground_estimator, min_y=odo.ground_min_y,
                                          focal_px=mean_focal(K0, K1))

            def direct():
                if images is None:
                    return None
                from epigraph_vo.odometry.road_alignment import ground_height_direct

                return ground_height_direct(images[0], images[1], K0, K1, estimate.R, estimate.t,
                                            min_y=odo.ground_min_y, camera_height_m=odo.camera_height_m,
                                            pitch_deg=self._road_pitch.pitch_deg)

            fits = {"first": (direct, matched), "both": (matched, direct), "fallback": (matched, direct),
                    "none": (matched,)}[odo.road_direct]
            answers = (h for h in (fit() for fit in fits) if h is not None)  # lazily: first stops early
            height = (tuple(answers) or None) if odo.road_direct == "both" else next(answers, None)
            if height is None and landmarks is not None:  # built only where _uses_landmarks()
                relative = relative_length(landmarks, matches.kpts0[inl], x1, x2, estimate.R, estimate.t)
        return self.scale.length(dt, stamp, regressed=estimate.scale, ground=height, relative=relative)

    def _uses_landmarks(self) -> bool:
        """Only ``ground_plane`` falls back on the keyframes' landmarks: no other policy needs them."""
        return self.scale.policy == "ground_plane" and self.config.odometry.landmark_scale

    def _adopt_prefetched(self, frame) -> float | None:
        """Hand the features ``prefetch`` computed for this frame to the matcher's cache; the
        prefetches before it will never be used. Returns how long it waited for them (ms), or
        None where the frame was not described ahead."""
        with self._prefetch_lock:
            if not any(f is frame for f, _ in self._prefetched):
                return None
            while self._prefetched[0][0] is not frame:
                self._prefetched.popleft()
            _, pending = self._prefetched.popleft()
        t0 = time.perf_counter()
        try:
            described = pending.result()
        except Exception:  # noqa: BLE001 - the matcher describes it again, and reports why
            log.debug("odometry: prefetched description failed", exc_info=True)
            return None
        self.matcher.remember(self._frame_id, described)
        return ms_since(t0)

    def _start_keyframe(self, stamp: float, image: np.ndarray, K: np.ndarray, T: np.ndarray) -> None:
        """This frame, at pose ``T``, becomes the keyframe tracking (and the mapper) starts from."""
        self._add_keyframe(Keyframe(self._frame_id, stamp, image, K, T, self._last_cov.copy()))
        if self.mapper is not None:
            self.mapper.start(self._frame_id, T, K)
        self._previous = self.keyframes.newest

    def _add_keyframe(self, kf: Keyframe) -> None:
        self.keyframes.add(kf)
        if self.record_keyframes:
            self.keyframe_poses[kf.frame_id] = kf.T_odom_cam.copy()

    def _apply_refinements(self) -> dict[int, np.ndarray]:
        """Take the mapper's refined keyframe poses; the last pose follows the newest correction.
        Returns the keyframes that moved (id -> new T_odom_cam)."""
        if self.mapper is None:
            return {}
        refined = self.mapper.collect()
        correction = apply_refinement(self.keyframes, refined)
        if correction is None:
            return {}
        self._last_T = correction @ self._last_T
        newest = max(i for i in refined if any(kf.frame_id == i for kf in self.keyframes))
        moved = {kf.frame_id: kf.T_odom_cam.copy() for kf in self.keyframes
                 if kf.frame_id in refined or kf.frame_id > newest}
        if self.record_keyframes:
            self.keyframe_poses.update(moved)
        return moved

    def _jump_back(self, stamp: float) -> float | None:
        """How far the stamps jumped back (s) where ``stamp`` confirms another stream, else None.

        A frame more than ``odometry.max_gap_s`` before the last one is remembered; the next one
        confirms it when it follows it within ``max_gap_s`` and is still before the last frame."""
        last, jumped_to, max_gap = self._last_stamp, self._jumped_to, self.config.odometry.max_gap_s
        if last is None or not np.isfinite(stamp) or stamp >= last:
            self._jumped_to = None
            return None
        if jumped_to is not None and 0.0 < stamp - jumped_to <= max_gap:
            return last - stamp
        self._jumped_to = stamp if last - stamp > max_gap else None
        return None

    def _in_order(self, stamp: float) -> bool:
        """False (with a throttled warning) for a stamp that is not a number or not after the last."""
        if not np.isfinite(stamp):
            self._warnings.warning("stamp", "odometry: frame dropped: it has no valid stamp")
            return False
        if self._last_stamp is None or stamp > self._last_stamp:
            return True
        kind = "duplicate" if stamp == self._last_stamp else "stale"
        self._warnings.warning(kind, f"odometry: {kind} frame dropped: stamp {stamp:.6f} s is not after "
                               f"the last frame's {self._last_stamp:.6f} s")
        return False

    def _break(self) -> None:
        """A stamp gap: forget the keyframes and the velocity, so nothing is extrapolated over it."""
        self.keyframes.clear()
        self._previous = None
        self._velocity = None

    def _flag_break(self, est: OdometryEstimate, gap: float) -> None:
        """The first frame after a gap: its pose is the last one, reported lost (motion unknown)."""
        lost = np.eye(6) * self.config.odometry.lost_sigma ** 2
        est.lost, est.covariance, est.delta_covariance, est.tracked_by = True, lost, lost.copy(), "lost"
        est.message = (f"{gap:.3f} s since the last frame > odometry.max_gap_s="
                       f"{self.config.odometry.max_gap_s}: a break, tracking restarts here")

    def _remember(self, stamp: float, T: np.ndarray, cov: np.ndarray, delta: np.ndarray | None) -> None:
        if delta is not None and self._last_stamp is not None and stamp > self._last_stamp:
            self._velocity = (delta, stamp - self._last_stamp)
        self._last_stamp, self._last_T, self._last_cov = stamp, T, cov

    def _predict(self, stamp: float) -> np.ndarray:
        """Constant velocity: the last good inter-frame motion, rescaled to this frame's dt."""
        if self._velocity is None or self._last_stamp is None:
            return self._last_T.copy()
        delta, dt = self._velocity
        ratio = max(stamp - self._last_stamp, 0.0) / dt if dt > 0 else 1.0
        step = make_pose(so3_exp(so3_log(delta[:3, :3]) * ratio), delta[:3, 3] * ratio)
        return self._last_T @ step

    def _step_covariance(self, T_odom_kf: np.ndarray, length: float, n_inliers: int) -> np.ndarray:
        """Covariance of one relative pose in odom: shrinks as ``1/n_inliers``, grows with length."""
        odo = self.config.odometry
        k = 100.0 / max(n_inliers, 1)
        sigma_t = odo.sigma_trans_rel * max(length, 0.05)
        sigma_r = np.radians(odo.sigma_rot_deg)
        R = T_odom_kf[:3, :3]
        cov = np.zeros((6, 6))
        cov[:3, :3] = R @ (np.eye(3) * sigma_t ** 2 * k) @ R.T
        cov[3:, 3:] = np.eye(3) * sigma_r ** 2 * k
        return cov


def overlapped(vo: VisualOdometry, frames: Iterable) -> Iterator:
    """``vo.process`` over ``frames`` in order, describing frame k+1 while frame k is solved
    (:meth:`VisualOdometry.prefetch`): the same estimates, each ready sooner."""
    end = object()
    upcoming = iter(frames)
    nxt = next(upcoming, end)
    while nxt is not end:
        frame, nxt = nxt, next(upcoming, end)
        if nxt is not end:
            vo.prefetch(nxt)
        yield vo.process(frame)


def _landmarks(kpts0: np.ndarray, kpts1: np.ndarray, K0: np.ndarray, K1: np.ndarray, estimate,
               length: float) -> tuple[np.ndarray, np.ndarray]:
    """A new keyframe's landmarks: its inlier keypoints and their depths in metres in its camera."""
    from epigraph_vo.geometry import normalize_points
    from epigraph_vo.odometry.landmark_scale import triangulated_depths

    x1, x2 = normalize_points(kpts0, K0), normalize_points(kpts1, K1)
    t = np.asarray(estimate.t, dtype=float)
    z2 = triangulated_depths(x1, x2, estimate.R, t / np.linalg.norm(t), camera=2) * length
    keep = np.isfinite(z2)
    return np.asarray(kpts1, dtype=np.float32)[keep], z2[keep]


def relative_pose_with_length(R: np.ndarray, t: np.ndarray, length: float) -> np.ndarray:
    """``T_rel`` (pose of camera 2 in camera 1) from ``X_2 = R X_1 + t`` with ``|t|`` set to ``length``."""
    t = np.asarray(t, dtype=float)
    n = np.linalg.norm(t)
    t = t / n * length if n > 0 else np.zeros(3)
    return invert(make_pose(R, t))


def _describe(matcher, frame):
    """The prefetch thread's work: the frame's image (a node's is undistorted on first use), described."""
    return matcher.describe(getattr(frame, "image", None))


def _stamp_of(frame) -> float:
    try:
        stamp = float(frame.stamp)
    except (AttributeError, TypeError, ValueError):
        return float("nan")
    return stamp


def _checked_image_and_K(frame) -> tuple[np.ndarray, np.ndarray]:
    """The frame's grayscale image and K, or TrackingLost with the reason."""
    from epigraph_vo.matching.base import to_gray

    image = getattr(frame, "image", None)
    K = np.asarray(getattr(frame, "K", np.full((3, 3), np.nan)), dtype=float)
    if image is None:
        raise TrackingLost("frame has no image")
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise TrackingLost("frame has no valid intrinsics K")
    try:
        gray = to_gray(image)
    except Exception as exc:  # noqa: BLE001 - any malformed image is a lost frame, not a crash
        raise TrackingLost(f"unusable image: {exc}") from None
    if int(gray.max()) - int(gray.min()) < 8:
        raise TrackingLost("image has no contrast (black, white or covered lens)")
    return gray, K
