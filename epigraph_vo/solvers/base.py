"""The relative-pose solver interface shared by the classical baselines and the graph network.

A solver turns matches and intrinsics into a :class:`PoseEstimate`. The odometry pipeline, the
``pose`` command and every benchmark call solvers only through this interface, so a classical
solver and a network are compared on exactly the same matches.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from epigraph_vo.matching.base import Matches


@dataclass
class PoseEstimate:
    """The relative pose of image 2 in image 1 (``CONVENTIONS.md``).

    R, t: ``X_2 = R X_1 + t`` with ``|t| = 1`` (the direction; OpenCV's ``recoverPose`` form).
    scale: the metric magnitude of the translation where the solver predicts one, else None.
    inliers: ``[N]`` bool over the input matches (or the solver's own notion of support).
    n_nodes: nodes in the epipolar graph (0 for classical solvers).
    timing_ms: milliseconds per stage, e.g. ``{"graph": 3.1, "network": 2.0}``.
    ok: False when the estimate is unusable (too few matches, degenerate, NaN).
    runners_up: the solver's next poses, best first, for a caller whose own checks refuse this
    one (the odometry's motion gates); the network's consensus candidates, empty for the others.
    displaced: where the solver's car prior replaced its consensus (the network's arc step: that
    consensus moved the camera sideways), the pose it replaced, with this one first among its
    runners-up; a caller with more to go on (the odometry: other references, a rematch along
    its predicted motion) tracks with that and keeps this pose for its last resort. None
    elsewhere.
    """

    R: np.ndarray
    t: np.ndarray
    inliers: np.ndarray
    scale: float | None = None
    n_nodes: int = 0
    timing_ms: dict = field(default_factory=dict)
    ok: bool = True
    message: str = ""
    runners_up: tuple = ()
    displaced: "PoseEstimate | None" = None

    @property
    def T_rel(self) -> np.ndarray:
        """``[4, 4]`` pose of camera 2 in camera 1: ``inv([R | t * s])``, with ``s = scale or 1``."""
        s = 1.0 if self.scale is None else float(self.scale)
        T = np.eye(4)
        T[:3, :3] = self.R.T
        T[:3, 3] = -self.R.T @ (np.asarray(self.t, dtype=float) * s)
        return T

    @classmethod
    def failure(cls, n: int, message: str, timing_ms: dict | None = None) -> "PoseEstimate":
        return cls(R=np.eye(3), t=np.array([0.0, 0.0, 1.0]), inliers=np.zeros(n, dtype=bool),
                   ok=False, message=message, timing_ms=dict(timing_ms or {}))


class RelativePoseSolver:
    """Base class: ``solve(matches, K0, K1) -> PoseEstimate``; never raises on bad geometry
    (it returns ``PoseEstimate.failure``), so the odometry loop can always continue."""

    name = "base"

    def solve(self, matches: Matches, K0: np.ndarray, K1: np.ndarray) -> PoseEstimate:
        raise NotImplementedError

    def solve_pair(self, matches: Matches, K0: np.ndarray, K1: np.ndarray, image0: np.ndarray,
                   image1: np.ndarray) -> PoseEstimate:
        """The same, given the two grey images too (``uint8 [H, W]``): what the odometry calls.
        Solvers of matches ignore the images; image regressors use nothing else."""
        return self.solve(matches, K0, K1)
