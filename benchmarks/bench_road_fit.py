"""How well the road fits measure the road, given the true pose: ``odometry.ground_min_y`` values.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_road_fit.py --sequence SEQ \\
        [--min-y 0.02,0.1] [--every 3] [--offsets 1,3,5] [--fits matched,direct]

For pairs ``offsets`` frames apart (starting every ``every``-th frame) of a KITTI-layout sequence
with ground truth, under the *true* pose and for each ``min_y``:

- ``matched``: the default matcher's matches within 1 px (Sampson) of that pose, fitted with
  ``road_plane.ground_height_unit`` (the default estimator and its fallback);
- ``direct``: the two images aligned on the road, ``road_alignment.ground_height_direct``.

It prints, per fit, ``min_y`` and offset, how many pairs get a fit and the fitted height over the
true one (``odometry.camera_height_m`` over the true baseline): the road fit's own error, with the
pose's left out.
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
    p.add_argument("--fits", default="matched,direct", help="matched (the matched road points) | "
                   "direct (the images aligned), comma-separated")
    return p.parse_args(argv)


def main(argv=None) -> int:
    from tqdm import tqdm

    from epigraph_vo import config
    from epigraph_vo.data.kitti import KittiError, KittiSequence
    from epigraph_vo.geometry import invert, normalize_points
    from epigraph_vo.geometry.epipolar import sampson_residuals
    from epigraph_vo.geometry.se3 import skew
    from epigraph_vo.matching import make_matcher
    from epigraph_vo.odometry.road_alignment import ground_height_direct
    from epigraph_vo.odometry.road_plane import ground_height_unit

    args = parse_args(argv)
    min_ys = [float(v) for v in args.min_y.split(",")]
    offsets = [int(v) for v in args.offsets.split(",")]
    fits = args.fits.split(",")
    if not set(fits) <= {"matched", "direct"}:
        print(f"bench_road_fit: --fits {args.fits}: each must be matched or direct", file=sys.stderr)
        return 2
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

    ratios = {(f, y, d): [] for f in fits for y in min_ys for d in offsets}
    starts = range(0, len(T) - max(offsets), args.every)
    h = cfg.odometry.camera_height_m
    for i in tqdm(starts, desc="pairs", unit="start"):
        for d in offsets:
            T21 = invert(T[i + d]) @ T[i]
            length = float(np.linalg.norm(T21[:3, 3]))
            if length < 0.3:
                continue
            R, t = T21[:3, :3], T21[:3, 3] / length
            if "matched" in fits:
                m = matcher.match(image(i), image(i + d))
                x1, x2 = normalize_points(m.kpts0, K), normalize_points(m.kpts1, K)
                keep = np.abs(sampson_residuals(skew(t) @ R, x1, x2)) * K[0, 0] < 1.0
            for y in min_ys:
                for f in fits:
                    if f == "matched":
                        fit = ground_height_unit(x1[keep], x2[keep], R, t, min_y=y, rng=np.random.default_rng(i),
                                                 focal_px=K[0, 0])
                    else:
                        fit = ground_height_direct(image(i), image(i + d), K, K, R, t, min_y=y, camera_height_m=h)
                    ratios[f, y, d].append(np.nan if fit is None else fit.height * length / h)
    print("| fit | ground_min_y | frames apart | pairs fitted | median fitted / true height | within 5 % "
          "| within 10 % | off by > 25 % |")
    print("|---|---|---|---|---|---|---|---|")
    for (f, y, d), values in ratios.items():
        r = np.array(values)
        fitted = r[np.isfinite(r)]
        err = np.abs(np.log(fitted)) if len(fitted) else np.array([np.nan])
        print(f"| {f} | {y:g} | {d} | {len(fitted)} of {len(r)} | "
              f"{np.median(fitted) if len(fitted) else float('nan'):.3f} | {np.mean(err < np.log(1.05)):.0%} | "
              f"{np.mean(err < np.log(1.1)):.0%} | {np.mean(err > np.log(1.25)):.0%} |")
    return 0


if __name__ == "__main__":
    from interruptible import run

    run(main)
