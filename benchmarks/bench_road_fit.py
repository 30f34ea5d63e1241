"""How well the road fit measures the road, given the true pose: ``odometry.ground_min_y`` values.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_road_fit.py --sequence SEQ \\
        [--min-y 0.02,0.1] [--every 3] [--offsets 1,3,5]

For pairs ``offsets`` frames apart (starting every ``every``-th frame) of a KITTI-layout sequence
with ground truth, this matches with the default matcher, keeps the matches within 1 px (Sampson)
of the *true* pose, and fits the road with ``road_plane.ground_height_unit`` under that pose (the
default estimator and its fallback), for each ``min_y``. It prints how many pairs get a fit and
the fitted height over the true one (``odometry.camera_height_m`` over the true baseline): the
road fit's own error, with the pose's left out.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sequence", required=True, help="KITTI-layout sequence folder with poses")
    p.add_argument("--min-y", default="0.02,0.1", help="odometry.ground_min_y values")
    p.add_argument("--every", type=int, default=3, help="a pair starts at every N-th frame")
    p.add_argument("--offsets", default="1,3,5", help="frames between the two of a pair")
    return p.parse_args(argv)


def main(argv=None) -> int:
    from tqdm import tqdm

    from epigraph_vo import config
    from epigraph_vo.data.kitti import KittiError, KittiSequence
    from epigraph_vo.geometry import invert, normalize_points
    from epigraph_vo.geometry.epipolar import sampson_residuals
    from epigraph_vo.geometry.se3 import skew
    from epigraph_vo.matching import make_matcher
    from epigraph_vo.odometry.road_plane import ground_height_unit

    args = parse_args(argv)
    min_ys = [float(v) for v in args.min_y.split(",")]
    offsets = [int(v) for v in args.offsets.split(",")]
    try:
        seq = KittiSequence(Path(args.sequence))
    except KittiError as exc:
        print(f"bench_road_fit: {exc}", file=sys.stderr)
        return 2
    if seq.poses is None:
        print(f"bench_road_fit: {seq.poses_path}: no ground truth", file=sys.stderr)
        return 2
    T, K, image = seq.poses, seq.K, seq.image
    cfg = config.from_dict({})
    matcher = make_matcher(cfg.matcher)

    ratios = {y: [] for y in min_ys}
    starts = range(0, len(T) - max(offsets), args.every)
    for i in tqdm(starts, desc="pairs", unit="start"):
        for d in offsets:
            T21 = invert(T[i + d]) @ T[i]
            length = float(np.linalg.norm(T21[:3, 3]))
            if length < 0.3:
                continue
            R, t = T21[:3, :3], T21[:3, 3] / length
            m = matcher.match(image(i), image(i + d))
            x1, x2 = normalize_points(m.kpts0, K), normalize_points(m.kpts1, K)
            keep = np.abs(sampson_residuals(skew(t) @ R, x1, x2)) * K[0, 0] < 1.0
            for y in min_ys:
                fit = ground_height_unit(x1[keep], x2[keep], R, t, min_y=y, rng=np.random.default_rng(i),
                                         focal_px=K[0, 0])
                ratios[y].append(np.nan if fit is None else fit.height * length / cfg.odometry.camera_height_m)
    print("| ground_min_y | pairs fitted | median fitted / true height | within 5 % | within 10 % | off by > 25 % |")
    print("|---|---|---|---|---|---|")
    for y in min_ys:
        r = np.array(ratios[y])
        fitted = r[np.isfinite(r)]
        err = np.abs(np.log(fitted)) if len(fitted) else np.array([np.nan])
        print(f"| {y:g} | {len(fitted)} of {len(r)} | {np.median(fitted) if len(fitted) else float('nan'):.3f} | "
              f"{np.mean(err < np.log(1.05)):.0%} | {np.mean(err < np.log(1.1)):.0%} | {np.mean(err > np.log(1.25)):.0%} |")
    return 0


if __name__ == "__main__":
    from interruptible import run

    run(main)
