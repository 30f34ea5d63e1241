"""One window's bundle-adjustment outcome, and the per-window profile (the paper's BA table)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class BAResult:
    """One window's outcome.

    poses: keyframe id -> ``[4, 4]`` ``T_w_c`` after refinement (the input poses when skipped).
    skipped: why the window was not solved (no parallax, too few landmarks, gtsam failure); ``""``
    when it was. n_rejected: observations rejected as outliers (reprojection > threshold).
    window_ms: the whole step (tracks, triangulation, graph, solves, rejection); residual_ms:
    one ``graph.error(values)``; jacobian_ms: one ``graph.linearize(values)``, both at the solution.
    errors: the graph's error (0.5 * sum of squared whitened residuals) before and after.
    """

    poses: dict[int, np.ndarray]
    n_landmarks: int = 0
    n_observations: int = 0
    n_rejected: int = 0
    skipped: str = ""
    window_ms: float = 0.0
    residual_ms: float = 0.0
    jacobian_ms: float = 0.0
    iterations: int = 0
    initial_error: float = float("nan")
    final_error: float = float("nan")

    @property
    def ok(self) -> bool:
        return not self.skipped

    def timing(self) -> dict[str, float]:
        return {"window_ms": self.window_ms, "residual_ms": self.residual_ms,
                "jacobian_ms": self.jacobian_ms}


@dataclass
class BAProfile:
    """Per-window timings in ms over a run, for ``timing.json`` (``ba.window_ms`` and so on)."""

    window_ms: list[float] = field(default_factory=list)
    residual_ms: list[float] = field(default_factory=list)
    jacobian_ms: list[float] = field(default_factory=list)
    n_landmarks: list[int] = field(default_factory=list)
    n_skipped: int = 0

    def add(self, result: BAResult) -> None:
        """Record a solved window; skipped windows are only counted."""
        if not result.ok:
            self.n_skipped += 1
            return
        self.window_ms.append(result.window_ms)
        self.residual_ms.append(result.residual_ms)
        self.jacobian_ms.append(result.jacobian_ms)
        self.n_landmarks.append(result.n_landmarks)

    def as_dict(self) -> dict:
        return {"window_ms": list(self.window_ms), "residual_ms": list(self.residual_ms),
                "jacobian_ms": list(self.jacobian_ms), "n_landmarks": list(self.n_landmarks),
                "n_skipped": self.n_skipped}

    def summary(self) -> dict[str, dict[str, float]]:
        """Median and 90th percentile of each timing, ms."""
        out = {}
        for name in ("window_ms", "residual_ms", "jacobian_ms"):
            values = np.asarray(getattr(self, name), dtype=float)
            if not len(values):
                values = np.array([np.nan])
            out[name] = {"median": float(np.median(values)),
                         "p90": float(np.percentile(values, 90))}
        return out
