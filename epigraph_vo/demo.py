"""`make demo`: what the project does, end to end, on data it ships.

Interim body: until the odometry pipeline lands, it evaluates the shipped example trajectory
(``examples/trajectory/``: a car-like ground truth and a drifting monocular estimate), printing the
metrics table and writing ``out/demo/metrics.json`` and ``out/demo/trajectory.png``.
"""
from __future__ import annotations

import sys
from pathlib import Path

from epigraph_vo import cli

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "trajectory"
OUT = Path("out") / "demo"


def main() -> int:
    """Evaluate the example, Sim(3)-aligned (monocular scale); the CLI's exit code."""
    return cli.main([
        "evaluate", "--gt", str(EXAMPLE / "gt.kitti"), "--est", str(EXAMPLE / "est.kitti"),
        "--align", "sim3", "--json", str(OUT / "metrics.json"),
        "--plot", str(OUT / "trajectory.png"),
    ])


if __name__ == "__main__":
    sys.exit(main())
