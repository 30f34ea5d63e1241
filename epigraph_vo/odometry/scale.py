"""Scale policies: where the metric length of a monocular translation comes from, and the speed
filter that fuses their measurements (the road: ``road_plane``; shared points: ``landmark_scale``)."""
from __future__ import annotations

from epigraph_vo.odometry.road_plane import GroundHeight

MEASURED_REL_SIGMA_MIN = 0.02  # no length measurement is trusted to better than this share
REGRESSED_REL_SIGMA = 0.1  # the network's regressed magnitude: 1-sigma as a share of it
GATE_SIGMAS = 3.0  # a speed this many sigmas off the filter's is refused ...
MAX_REFUSED = 3  # ... unless it is the 4th in a row: then the filter starts again from it


class ScalePolicy:
    """The length in metres of the translation between a keyframe and a frame ``dt`` seconds later.

    - ``regressed``: the magnitude the network regresses (the paper's).
    - ``ground_plane``: the road seen in both images, fitted with a unit baseline, must lie
      ``camera_height_m`` below the camera (the classical monocular car-VO scale cue); where no
      road is fitted, the keyframe's landmarks give the length (``landmark_scale``).
    - ``constant_speed``: ``speed_prior_mps * dt``.
    - ``external``: the latest speed given to :meth:`set_external_speed` (wheel odometry, GNSS).

    ``regressed`` and ``ground_plane`` measure a speed (the length over ``dt``) with a 1-sigma of
    its own, and a Kalman filter on the speed fuses them: between frames the speed may change
    by ``speed_accel_mps2`` per second (1-sigma), so a noisy road fit moves it little and a
    sure one much, and a measurement more than ``GATE_SIGMAS`` off is refused (after
    ``MAX_REFUSED`` refusals in a row the filter restarts from the next one: the motion did
    change). When a policy has no measurement for a frame (a classical solver under
    ``regressed``, neither road nor landmarks under ``ground_plane``, no external speed yet) the
    filtered speed carries on, and before any measurement the prior speed.
    """

    def __init__(self, policy: str, speed_prior_mps: float, camera_height_m: float,
                 speed_accel_mps2: float):
        self.policy = policy
        self.speed_prior_mps = float(speed_prior_mps)
        self.camera_height_m = float(camera_height_m)
        self.speed_accel_mps2 = float(speed_accel_mps2)
        self.reset()

    def set_external_speed(self, speed_mps: float) -> None:
        self._speed, self._var = abs(float(speed_mps)), 0.0

    def reset(self) -> None:
        self._speed: float | None = None  # the filtered (or externally given) speed, m/s
        self._var = 0.0  # its variance, (m/s)^2
        self._stamp: float | None = None  # when it was last predicted to
        self._refused = 0  # measurements refused in a row

    @property
    def speed(self) -> float:
        return self._speed if self._speed is not None else self.speed_prior_mps

    def length(self, dt: float, stamp: float | None = None, regressed: float | None = None,
               ground: GroundHeight | None = None,
               relative: tuple[float, float] | None = None) -> float:
        """Metres travelled in ``dt`` s up to ``stamp`` (s; None: the filter is not moved in time).

        ground: the road's height (``road_plane.ground_height_unit``); relative: the length and its
        relative 1-sigma from the keyframe's landmarks (``landmark_scale.relative_length``), which
        ``ground_plane`` measures with where the road gives nothing."""
        dt = max(float(dt), 0.0)
        measured, rel_sigma = None, None
        if self.policy == "regressed" and regressed is not None and regressed > 0:
            measured, rel_sigma = float(regressed), REGRESSED_REL_SIGMA
        elif self.policy == "ground_plane" and ground is not None and ground.height > 0:
            measured = self.camera_height_m / ground.height
            rel_sigma = ground.rel_sigma
        elif self.policy == "ground_plane" and relative is not None and relative[0] > 0:
            measured, rel_sigma = relative
        if self.policy in ("regressed", "ground_plane"):
            self._predict(stamp)
        if measured is not None and dt <= 0:
            return measured
        if measured is not None:
            self._update(measured / dt, max(rel_sigma, MEASURED_REL_SIGMA_MIN) * measured / dt)
        return self.speed * dt

    def _predict(self, stamp: float | None) -> None:
        if stamp is None:
            return
        if self._stamp is not None and self._speed is not None and stamp > self._stamp:
            self._var += (self.speed_accel_mps2 * (stamp - self._stamp)) ** 2
        self._stamp = stamp if self._stamp is None else max(self._stamp, stamp)

    def _update(self, speed: float, sigma: float) -> None:
        if self._speed is None:
            self._speed, self._var, self._refused = speed, sigma ** 2, 0
            return
        innovation, total = speed - self._speed, self._var + sigma ** 2
        if innovation ** 2 > GATE_SIGMAS ** 2 * total:
            self._refused += 1
            if self._refused > MAX_REFUSED:
                self._speed, self._var, self._refused = speed, sigma ** 2, 0
            return
        gain = self._var / total
        self._speed += gain * innovation
        self._var *= 1.0 - gain
        self._refused = 0
