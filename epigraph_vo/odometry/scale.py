"""Scale policies: where the metric length of a monocular translation comes from."""
from __future__ import annotations

from epigraph_vo.errors import EpigraphError

POLICIES = ("regressed", "constant_speed", "external")


class ScaleError(EpigraphError):
    """An unknown scale policy."""


class ScalePolicy:
    """The length in metres of the translation between a keyframe and a frame ``dt`` seconds later.

    - ``regressed``: the magnitude the network regresses (the paper's); solvers without one
      (RANSAC, MAGSAC++) fall back to the constant-speed prior.
    - ``constant_speed``: ``speed_mps * dt``.
    - ``external``: the latest speed given to :meth:`set_external_speed` (wheel odometry, GNSS),
      times ``dt``; the prior until the first one arrives.
    """

    def __init__(self, policy: str, speed_prior_mps: float):
        if policy not in POLICIES:
            raise ScaleError(f"odometry.scale_policy must be one of {', '.join(POLICIES)}, got '{policy}'")
        self.policy = policy
        self.speed_prior_mps = float(speed_prior_mps)
        self._external_speed: float | None = None

    def set_external_speed(self, speed_mps: float) -> None:
        self._external_speed = abs(float(speed_mps))

    def length(self, regressed: float | None, dt: float) -> float:
        dt = max(float(dt), 0.0)
        if self.policy == "regressed" and regressed is not None and regressed > 0:
            return float(regressed)
        if self.policy == "external" and self._external_speed is not None:
            return self._external_speed * dt
        return self.speed_prior_mps * dt
