"""Local BA on rendered images with real SIFT matches: does it improve the chained odometry?

Renders ``--frames`` images of the procedural street (every frame a keyframe, about 1 m apart),
matches each with the previous ``--pairs`` frames by SIFT (features detected once per frame, so
keypoints chain into tracks), solves each pair with OpenCV's USAC_MAGSAC, and gives each relative
pose the true step length times ``1 + N(0, --scale-noise)`` (standing in for the network's
regressed scale). The odometry chains those relative poses; BA refines the same chain in windows
of ``--window`` keyframes, fed with the MAGSAC inliers. Printed: the Sim(3)-aligned ATE, the
raw position RMSE and the rotation RMSE, with and without BA, and the BA timings per window.

    .venv/bin/python benchmarks/bench_ba_rendered.py --frames 40
"""
from __future__ import annotations

import argparse
import sys

import numpy as np


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=40)
    p.add_argument("--window", type=int, default=10)
    p.add_argument("--pairs", type=int, default=2, help="matched keyframes before each")
    p.add_argument("--scale-noise", type=float, default=0.05, help="relative step-length noise")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=192)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a ba config key, e.g. --set max_iterations=3")
    return p.parse_args(argv)


def render(args):
    from tqdm import tqdm

    from epigraph_vo.data.render.sequence import StreetSequence

    seq = StreetSequence(args.frames, seed=args.seed, width=args.width, height=args.height)
    images = [seq.image(i) for i in tqdm(range(args.frames), desc="render", unit="frame")]
    return seq, images


def relative_pose(matcher, solver, images, K, i, j, step_m, scale_noise, rng):
    """``(T_rel [4, 4], inlier pixels of i, of j)`` of frames i -> j, or None if MAGSAC fails;
    the step length is ``step_m`` with a relative Gaussian error of ``scale_noise``."""
    matches = matcher.match_frames(i, images[i], j, images[j])
    est = solver.solve(matches, K, K)
    if not est.ok:
        return None
    est.scale = step_m * (1.0 + rng.normal(0.0, scale_noise))
    inl = np.asarray(est.inliers, dtype=bool)
    return est.T_rel, matches.kpts0[inl], matches.kpts1[inl]


def run(args) -> dict:
    from tqdm import tqdm

    from epigraph_vo.ba import BAProfile, make_bundle_adjuster
    from epigraph_vo.config import from_dict
    from epigraph_vo.matching import make_matcher
    from epigraph_vo.solvers import make_solver

    overrides = {"enabled": True, "window": args.window}
    import yaml

    for item in args.set:
        key, _, value = item.partition("=")
        overrides[key.strip()] = yaml.safe_load(value)
    cfg = from_dict({"ba": overrides, "solver": {"method": "magsac"}})
    import cv2

    cv2.setRNGSeed(args.seed)  # OpenCV's RANSAC draws: the same run twice
    seq, images = render(args)
    truth, K = seq.poses, seq.K
    matcher, solver = make_matcher(cfg.matcher), make_solver(cfg)
    ba, profile = make_bundle_adjuster(cfg.ba), BAProfile()
    rng = np.random.default_rng(args.seed)
    odometry, refined = [truth[0]], {}
    ba.add_keyframe(0, truth[0], K)
    for j in tqdm(range(1, args.frames), desc="odometry + BA", unit="kf"):
        step = np.linalg.norm(truth[j][:3, 3] - truth[j - 1][:3, 3])
        rel = relative_pose(matcher, solver, images, K, j - 1, j, step, args.scale_noise, rng)
        T_rel = rel[0] if rel else np.eye(4)  # a failed pair: stand still, as a lost tracker
        odometry.append(odometry[-1] @ T_rel)
        ba.add_keyframe(j, ba.pose(j - 1) @ T_rel, K)
        if rel:
            ba.add_relative_pose(j - 1, j, T_rel)
            ba.add_matches(j - 1, j, rel[1], rel[2])
        for d in range(2, args.pairs + 1):
            if j - d in ba.keyframes:
                far = relative_pose(matcher, solver, images, K, j - d, j, 1.0, 0.0, rng)
                if far:
                    ba.add_matches(j - d, j, far[1], far[2])
        result = ba.optimize()
        profile.add(result)
        refined.update(result.poses)
    final = np.stack([refined.get(f, odometry[f]) for f in range(args.frames)])
    return {"truth": truth, "odometry": np.stack(odometry), "ba": final, "profile": profile}


def report(out: dict) -> None:
    from epigraph_vo.evaluation.align import align_trajectory
    from epigraph_vo.evaluation.metrics import ape, ate_rmse

    truth = out["truth"]
    for name in ("odometry", "ba"):
        est = out[name]
        rot = np.sqrt(np.mean(ape(truth, est)[1] ** 2))
        raw = ate_rmse(truth, est)
        sim3 = ate_rmse(truth, align_trajectory(est, truth, "sim3"))
        print(f"{name:9s} Sim(3) ATE {sim3:.3f} m | raw position RMSE {raw:.3f} m | "
              f"rotation RMSE {rot:.3f} deg")
    prof = out["profile"]
    summary = prof.summary()
    print(f"BA windows solved {len(prof.window_ms)}, skipped {prof.n_skipped}; landmarks/window "
          f"median {np.median(prof.n_landmarks):.0f}; window_ms median "
          f"{summary['window_ms']['median']:.1f}, p90 {summary['window_ms']['p90']:.1f}")


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        out = run(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    report(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
