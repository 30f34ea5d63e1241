"""Scale policies: where the metric length of a monocular translation comes from, and the speed
filter that fuses their measurements (the road: ``road_plane``; shared points: ``landmark_scale``)."""
from __future__ import annotations

import math

import numpy as np

from epigraph_vo.odometry.road_alignment import ROAD_HEIGHTS
from epigraph_vo.odometry.road_plane import GroundHeight

MEASURED_REL_SIGMA_MIN = 0.02  # no length measurement is trusted to better than this share
REGRESSED_REL_SIGMA = 0.1  # the network's regressed magnitude: 1-sigma as a share of it
GATE_SIGMAS = 3.0  # a speed this many sigmas off the filter's (in m/s) is refused ...
MAX_REFUSED = 3  # ... unless it is the 4th in a row: then the filter starts again from it
# ... and a speed this many sigmas off the filter's as a ratio (in log) is refused too: a road fit
# errs by a factor, and a second without a measurement leaves the filter unsure by metres per
# second. Wider than GATE_SIGMAS, which it would otherwise tighten for a low measurement (the log
# is steeper below): on the sample bag one such fit, 3.1 sigmas below in log, was refused at 3.
GATE_RATIO_SIGMAS = 4.0
# A measurement that may be a gross error (GroundHeight.gross: the aligned road's weak fits) is
# also refused where it is more likely gross than good: the filter's Gaussian in log against a
# gross length spread evenly in log over GROSS_LOG_RANGE (the aligned fit's candidate heights).
GROSS_LOG_RANGE = math.log(ROAD_HEIGHTS[1] / ROAD_HEIGHTS[0])
# Before the first measurement the speed is the prior, unsure by this factor (in log, 1-sigma: a
# 10 m/s prior spans 3.7-27 m/s): the first measurement, if it may be gross, is judged against
# it (a prior of 0 judges none). In a tuning replay of the sample bag at 1.0 s a first aligned
# fit of 0.33 m/s, correlation 0.39, was taken as the speed while the car drove at 10.7 m/s, and
# two keyframes later the filter was still there.
PRIOR_LOG_SIGMA = 1.0


class ScalePolicy:
    """The length in metres of the translation between a keyframe and a frame ``dt`` seconds later.

    - ``regressed``: the magnitude the network regresses (the paper's).
    - ``ground_plane``: the road seen in both images, fitted with a unit baseline, must lie
      ``camera_height_m`` below the camera (the classical monocular car-VO scale cue); where no
      road is fitted, the keyframe's landmarks give the length (``landmark_scale``).
    - ``constant_speed``: ``speed_prior_mps * dt``.
    - ``external``: the latest speed given to :meth:`set_external_speed` (wheel odometry, GNSS).

    ``regressed`` and ``ground_plane`` measure a speed (the length over ``dt``) with a 1-sigma of
    its own, and a Kalman filter on the speed and the acceleration fuses them: between frames the
    speed may change by ``speed_accel_mps2`` per second (1-sigma), so a noisy road fit moves it
    little and a sure one much, and a measurement more than ``GATE_SIGMAS`` off in metres per
    second, or ``GATE_RATIO_SIGMAS`` as a ratio, or one more likely a gross error than a good fit
    (a weak aligned road: ``GroundHeight.gross``, ``GROSS_LOG_RANGE``), is refused (after
    ``MAX_REFUSED`` refusals in a row the filter restarts from the next one: the motion did
    change). An acceleration persists for about ``speed_accel_time_s`` (a first-order Markov
    acceleration, Singer 1970; 0: none is kept, the speed is a random walk): so the filter does
    not lag a steady acceleration, and where the measurements stop during one (the road out of
    reach at speed) the speed goes on by at most that acceleration times that time. When a
    policy has no measurement for a frame (a classical solver under ``regressed``, neither road
    nor landmarks under ``ground_plane``, no external speed yet) the filtered speed carries on
    so, and before any measurement the prior speed; the first measurement, where it may be
    gross, is judged against that prior (``PRIOR_LOG_SIGMA``) as later ones are against the
    filter.
    """

    def __init__(self, policy: str, speed_prior_mps: float, camera_height_m: float,
                 speed_accel_mps2: float, speed_accel_time_s: float):
        self.policy = policy
        self.speed_prior_mps = float(speed_prior_mps)
        self.camera_height_m = float(camera_height_m)
        self.speed_accel_mps2 = float(speed_accel_mps2)
        self.speed_accel_time_s = float(speed_accel_time_s)
        self.reset()

    def set_external_speed(self, speed_mps: float) -> None:
        self._speed, self._accel, self._cov = abs(float(speed_mps)), 0.0, np.zeros((2, 2))

    def reset(self) -> None:
        self._speed: float | None = None  # the filtered (or externally given) speed, m/s
        self._accel = 0.0  # the filtered acceleration, m/s^2 (0 while speed_accel_time_s is 0)
        self._cov = np.zeros((2, 2))  # covariance of (speed, acceleration)
        self._stamp: float | None = None  # when it was last predicted to
        self._refused = 0  # measurements refused in a row

    @property
    def measured(self) -> bool:
        """Whether :attr:`speed` comes from a measurement (or an external speed), not the prior."""
        return self._speed is not None

    @property
    def speed(self) -> float:
        return self._speed if self._speed is not None else self.speed_prior_mps

    def length(self, dt: float, stamp: float | None = None, regressed: float | None = None,
               ground: GroundHeight | tuple[GroundHeight, ...] | None = None,
               relative: tuple[float, float] | None = None) -> float:
        """Metres travelled in ``dt`` s up to ``stamp`` (s; None: the filter is not moved in time).

        ground: the road's height (``road_plane.ground_height_unit``,
        ``road_alignment.ground_height_direct``), or several of the same pair, which the filter
        takes in turn, each weighed by its sigma and gated on its own; relative: the length and its
        relative 1-sigma from the keyframe's landmarks (``landmark_scale.relative_length``), which
        ``ground_plane`` measures with where the road gives nothing."""
        dt = max(float(dt), 0.0)
        grounds = () if ground is None else (ground,) if isinstance(ground, GroundHeight) else tuple(ground)
        measured: list[tuple[float, float, float]] = []  # (length, its relative 1-sigma, gross share)
        if self.policy == "regressed" and regressed is not None and regressed > 0:
            measured = [(float(regressed), REGRESSED_REL_SIGMA, 0.0)]
        elif self.policy == "ground_plane":
            measured = [(self.camera_height_m / g.height, g.rel_sigma, g.gross) for g in grounds if g.height > 0]
            if not measured and relative is not None and relative[0] > 0:
                measured = [(*relative, 0.0)]
        if self.policy in ("regressed", "ground_plane"):
            self._predict(stamp)
        if measured and dt <= 0:
            return measured[0][0]
        for length, rel_sigma, gross in measured:
            self._update(length / dt, max(rel_sigma, MEASURED_REL_SIGMA_MIN) * length / dt, gross)
        return self.speed * dt

    def _predict(self, stamp: float | None) -> None:
        if stamp is None:
            return
        if self._stamp is not None and self._speed is not None and stamp > self._stamp:
            dt, tau, sigma_a = stamp - self._stamp, self.speed_accel_time_s, self.speed_accel_mps2
            # the speed's own random walk, and an acceleration that decays as exp(-dt / tau)
            keep = math.exp(-dt / tau) if tau > 0 else 0.0
            F = np.array([[1.0, tau * (1.0 - keep)], [0.0, keep]])
            self._speed, self._accel = self._speed + F[0, 1] * self._accel, keep * self._accel
            if self._speed < 0.0:  # braked to a stop: it does not drive backwards
                self._speed, self._accel = 0.0, 0.0
            Q = np.diag([(sigma_a * dt) ** 2, sigma_a ** 2 * (1.0 - keep ** 2) if tau > 0 else 0.0])
            self._cov = F @ self._cov @ F.T + Q
        self._stamp = stamp if self._stamp is None else max(self._stamp, stamp)

    def _restart(self, speed: float, sigma: float) -> None:
        accel_var = self.speed_accel_mps2 ** 2 if self.speed_accel_time_s > 0 else 0.0
        self._speed, self._accel, self._refused = speed, 0.0, 0
        self._cov = np.diag([sigma ** 2, accel_var])

    def _in_log(self, speed: float, sigma: float) -> tuple[float, float] | None:
        """``(log(speed / filtered speed), its variance)``: the innovation as a ratio, with the
        filter's and the measurement's relative variances; None where either speed is 0."""
        if self._speed <= 0 or speed <= 0:
            return None
        return math.log(speed / self._speed), self._cov[0, 0] / self._speed ** 2 + (sigma / speed) ** 2

    def _off_as_a_ratio(self, speed: float, sigma: float) -> bool:
        """Whether ``speed`` is more than ``GATE_RATIO_SIGMAS`` off the filter's as a ratio: a length
        measurement errs by a factor (a road fit at a third of the true length), and where the
        filter is unsure in metres per second (a second or more since its last measurement) a
        factor of 20 can lie within its sigmas there."""
        ratio = self._in_log(speed, sigma)
        return ratio is not None and ratio[0] ** 2 > GATE_RATIO_SIGMAS ** 2 * ratio[1]

    def _more_likely_gross(self, speed: float, sigma: float, gross: float) -> bool:
        """Whether ``speed``, from a kind of fit that is gross a share ``gross`` of the time, is
        more likely one of those than a good fit under the filter (in log: a good fit's density
        is the filter's Gaussian, a gross one's even over ``GROSS_LOG_RANGE``)."""
        ratio = self._in_log(speed, sigma) if gross > 0 else None
        return ratio is not None and _likelier_gross(gross, *ratio)

    def _gross_against_prior(self, speed: float, sigma: float, gross: float) -> bool:
        """:meth:`_more_likely_gross` for the first measurement, against the prior speed unsure by
        ``PRIOR_LOG_SIGMA`` (a prior of 0 judges none)."""
        if gross <= 0 or speed <= 0 or self.speed_prior_mps <= 0:
            return False
        log_var = PRIOR_LOG_SIGMA ** 2 + (sigma / speed) ** 2
        return _likelier_gross(gross, math.log(speed / self.speed_prior_mps), log_var)

    def _update(self, speed: float, sigma: float, gross: float = 0.0) -> None:
        if self._speed is None:  # the first measurement
            if not self._gross_against_prior(speed, sigma, gross):
                self._restart(speed, sigma)
            return
        innovation, total = speed - self._speed, self._cov[0, 0] + sigma ** 2
        if (innovation ** 2 > GATE_SIGMAS ** 2 * total or self._off_as_a_ratio(speed, sigma)
                or self._more_likely_gross(speed, sigma, gross)):
            self._refused += 1
            if self._refused > MAX_REFUSED:
                self._restart(speed, sigma)
            return
        gain = self._cov[:, 0] / total
        self._speed += gain[0] * innovation
        self._accel += gain[1] * innovation
        self._cov = self._cov - np.outer(gain, self._cov[0])
        self._refused = 0


def _likelier_gross(gross: float, log_ratio: float, log_var: float) -> bool:
    """Whether a length ``log_ratio`` (in log) off the expected one, with the variance
    ``log_var``, is more likely one of the share ``gross`` of gross fits (their density even over
    ``GROSS_LOG_RANGE``) than a good fit (the Gaussian)."""
    good = math.exp(-0.5 * log_ratio ** 2 / log_var) / math.sqrt(2 * math.pi * log_var)
    return gross / GROSS_LOG_RANGE > (1.0 - min(gross, 1.0)) * good
