"""What lens distortion costs the odometry, and what undistorting it (ros.undistort) gives back
(docs/BENCHMARKS.md, "A camera's image_raw: lens distortion").

  python benchmarks/bench_undistortion.py --sequence /work/tune/th55_320/sequences/00 [--frames 200]

The frames of a KITTI-layout sequence are seen through KITTI's own raw colour lens (its
calib_cam_to_cam.txt plumb_bob, about 90 px of barrel at a 1241x376 frame's corners), then
replayed three ways by every solver on the same frames: the pinhole frames (the ceiling), the
distorted frames as they come (what vo_node did before ros.undistort), and the distorted frames
undistorted as vo_node now does. Prints a markdown table.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

# KITTI raw 2011_09_26 calib_cam_to_cam.txt, camera 00: k1 k2 p1 p2 k3
KITTI_RAW_D = [-0.3691481, 0.1968681, 0.001353473, 0.0005677587, -0.06770705]
SOLVERS = ["magsac", "poselib", "network"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequence", required=True, help="a KITTI-layout sequence folder with poses")
    parser.add_argument("--frames", type=int, default=200, help="first N frames (>= 2)")
    parser.add_argument("--solvers", default=",".join(SOLVERS))
    args = parser.parse_args(argv)
    if args.frames < 2 or not Path(args.sequence).is_dir():
        print("bench_undistortion: error: --frames must be >= 2 and --sequence a folder", file=sys.stderr)
        return 2

    import numpy as np
    from tqdm import tqdm

    from epigraph_vo import config
    from epigraph_vo.apps.pipeline import OdometryPipeline
    from epigraph_vo.commands.replay import load_sequence
    from epigraph_vo.data.undistortion import CameraModel, Undistortion, through_lens

    from epigraph_vo.errors import EpigraphError

    try:
        frames, gt = load_sequence(args.sequence, config.from_dict({}))
        frames = [f for _, f in zip(range(args.frames), frames)]
    except EpigraphError as exc:
        print(f"bench_undistortion: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    if gt is None or len(frames) < 2:
        print(f"bench_undistortion: error: {args.sequence}: needs ground truth and 2 frames", file=sys.stderr)
        return 2
    K, (h, w) = frames[0].K, frames[0].image.shape
    undistortion = Undistortion(CameraModel(tuple(K.ravel()), tuple(KITTI_RAW_D), "plumb_bob",
                                            tuple(np.eye(3).ravel()), (), w, h))
    distorted = [f._replace(image=through_lens(f.image, K, KITTI_RAW_D)) for f in frames]
    inputs = {"pinhole": frames, "distorted, as they come": distorted,
              "distorted, undistorted": [f._replace(image=undistortion(f.image)) for f in distorted]}
    print(f"{args.sequence}: {len(frames)} frames of {w}x{h}, plumb_bob d={KITTI_RAW_D}\n")
    print("| solver | input | ATE [m] | RPE rot RMSE [deg] | lost |")
    print("| --- | --- | --- | --- | --- |")
    methods = args.solvers.split(",")
    with tqdm(total=len(methods) * len(inputs), desc="replays", unit="run", file=sys.stderr) as bar:
        for method in methods:
            cfg = config.from_dict({"solver.method": method})
            for name, seq in inputs.items():
                with tempfile.TemporaryDirectory() as tmp:
                    result = OdometryPipeline(seq, cfg, Path(tmp) / "run", gt=gt, progress=False).run()
                m = result.metrics
                bar.write(f"| {method} | {name} | {m['ate_rmse']:.3f} | {m['rpe_r_rmse']:.3f} | {result.n_lost} |",
                          file=sys.stdout)
                bar.update()
    return 0


if __name__ == "__main__":
    from interruptible import run
    run(main)
