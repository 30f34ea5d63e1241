"""How well the road fit measures the road, given the true pose: ``odometry.ground_min_y`` values.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_road_fit.py --sequence SEQ \\
        [--min-y 0.02,0.1] [--every 3] [--offsets 1,3,5]

For pairs ``offsets`` frames apart (starting every ``every``-th frame) of a KITTI-layout sequence
with ground truth, this matches with the default matcher, keeps the matches within 1 px (Sampson)
of the *true* pose, and fits the road with ``road_plane.ground_height_unit`` under that pose (the
default estimator and its fallback), for each ``min_y``. It prints how many pairs get a fit and
the fitted height over the true one (the camera's 1.65 m over the true baseline): the road fit's
own error, with the pose's left out.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

CAMERA_HEIGHT_M = 1.65  # the renderer's and KITTI's


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sequence", required=True, help="KITTI-layout sequence folder with poses")
    p.add_argument("--min-y", default="0.02,0.1", help="odometry.ground_min_y values")
    p.add_argument("--every", type=int, default=3, help="a pair starts at every N-th frame")
    p.add_argument("--offsets", default="1,3,5", help="frames between the two of a pair")
    return p.parse_args(argv)


def main(argv=None) -> int:
    import cv2
    from tqdm import tqdm

    from epigraph_vo import config
    from epigraph_vo.data.kitti import read_calib
    from epigraph_vo.geometry import invert, normalize_points
    from epigraph_vo.geometry.epipolar import sampson_residuals
    from epigraph_vo.geometry.se3 import skew
    from epigraph_vo.matching import make_matcher
    from epigraph_vo.odometry.road_plane import ground_height_unit

    args = parse_args(argv)
    seq = Path(args.sequence)
    min_ys = [float(v) for v in args.min_y.split(",")]
    offsets = [int(v) for v in args.offsets.split(",")]
    gt_path = seq.parent.parent / "poses" / f"{seq.name}.txt"
    if not gt_path.is_file() or not (seq / "calib.txt").is_file():
        print(f"bench_road_fit: {seq}: no ground truth ({gt_path}) or no calib.txt", file=sys.stderr)
        return 2
    poses = np.loadtxt(gt_path).reshape(-1, 3, 4)
    T = np.tile(np.eye(4), (len(poses), 1, 1))
    T[:, :3] = poses
    K = read_calib(seq / "calib.txt")["P0"][:, :3]
    matcher = make_matcher(config.from_dict({}).matcher)

    def image(k):
        return cv2.imread(str(seq / "image_0" / f"{k:06d}.png"), cv2.IMREAD_GRAYSCALE)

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
                ratios[y].append(np.nan if fit is None else fit.height * length / CAMERA_HEIGHT_M)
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
