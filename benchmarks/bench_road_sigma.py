"""How sure the aligned road fit is, by its best correlation: the calibration of its sigma.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_road_sigma.py --sequence SEQ [SEQ ...] \\
        [--steps 1,5,10] [--solver network] [--set KEY=VALUE ...]

Replays each KITTI-layout sequence (with ground truth) every ``step``-th frame through the
odometry, as ``eval-sequence`` does at that spacing, and records every aligned road fit
(``road_alignment.ground_height_direct``) with the pair it was made for: under the odometry's
own pose, so the pose's error is in it. Per band of the fit's best normalized cross-correlation
it prints how many fits there are, the robust spread (1.4826 x the median absolute deviation) of
``log(measured / true length)`` after removing the common median (the Sim(3) scale), the share
that err by more than 25 %, and the sigma the fit is given (``road_alignment._rel_sigma``).
``ROAD_SURE_NCC`` and ``ROAD_SIGMA_PER_NCC`` were read off this table on the tuning drives.
"""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

BANDS = (0.0, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0001)


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sequence", nargs="+", required=True, help="KITTI-layout sequence folders with poses")
    p.add_argument("--steps", default="1,5,10", help="replay every N-th frame, for each N")
    p.add_argument("--solver", default="network", help="solver.method of the replays")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="config override for every replay")
    return p.parse_args(argv)


def fits_of(seq: Path, step: int, cfg) -> list[tuple[float, float, float]]:
    """(correlation, log(measured / true length), sigma) of every aligned fit of one replay."""
    from bench_ground_scale import FitRecorder
    from epigraph_vo.apps.spacing import StridedFrames
    from epigraph_vo.data.kitti import KittiSequence
    from epigraph_vo.odometry import VisualOdometry

    frames = KittiSequence(seq)
    vo = VisualOdometry(cfg)
    with FitRecorder() as recorder:
        for frame in StridedFrames(frames, step):
            vo.process(frame)
    vo.close()
    return [(fit.correlation, err, fit.rel_sigma)
            for fit, err in recorder.errors(frames.stamps, frames.poses[:, :3, 3], cfg.odometry.camera_height_m)
            if fit.method == "direct"]


def table(rows: list[tuple[float, float, float]]) -> list[str]:
    corr, err, sigma = (np.array(c) for c in zip(*rows))
    err = err - np.median(err)
    lines = ["| best correlation | fits | robust spread | err > 25 % | its sigma (median) |",
             "|---|---|---|---|---|"]
    for lo, hi in zip(BANDS[:-1], BANDS[1:]):
        q = (corr >= lo) & (corr < hi)
        if q.any():
            e = err[q]
            spread = 1.4826 * np.median(np.abs(e - np.median(e)))
            lines.append(f"| {lo:.2f}-{min(hi, 1.0):.2f} | {q.sum()} | {spread:.3f} | "
                         f"{np.mean(np.abs(e) > np.log(1.25)):.0%} | {np.median(sigma[q]):.3f} |")
    return lines


def main(argv=None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    from tqdm import tqdm

    from epigraph_vo import config

    cfg = config.from_dict({**config.parse_overrides(args.overrides), "solver.method": args.solver})
    try:
        steps = [int(s) for s in args.steps.split(",")]
    except ValueError:
        print(f"bench_road_sigma: --steps {args.steps!r}: comma-separated integers", file=sys.stderr)
        return 2
    for seq in map(Path, args.sequence):
        if not (seq.parent.parent / "poses" / f"{seq.name}.txt").is_file():
            print(f"bench_road_sigma: {seq}: no ground truth", file=sys.stderr)
            return 2
    rows = []
    for seq, step in tqdm([(Path(s), k) for s in args.sequence for k in steps], desc="replays", file=sys.stderr):
        rows += fits_of(seq, step, cfg)
    if not rows:
        print("bench_road_sigma: no aligned road fit in any replay", file=sys.stderr)
        return 2
    print("\n".join(table(rows)))
    return 0


if __name__ == "__main__":
    from interruptible import run

    run(main)
