"""How much of a trajectory's ATE is the ground-plane scale's chance: solvers x plane seeds.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_ground_scale.py --sequence SEQ \\
        [--solvers network,magsac,poselib] [--seeds 5] [--set KEY=VALUE ...] [--sigma-quartiles]

``odometry.scale_policy: ground_plane`` finds the road in each pair's triangulated inliers with a
3-point RANSAC (``epigraph_vo/odometry/road_plane.py``) seeded by the frame number, so one replay is one
draw of that estimator's chance. This replays the sequence once per solver and plane seed (seed 0
is the shipped behaviour; seed k > 0 re-seeds every frame's plane RANSAC from its own stream) and
reports per solver the Sim(3) ATE of each seed, their median, and the spread of the per-step
scale: the standard deviation of ``log(|t_est| / |t_true|)`` over consecutive frames (steps
under 5 cm left out), after removing its median (the Sim(3) scale). The relative poses are the
same in every seed of a solver; only the metres change. (Under ``odometry.road_direct: first``,
the default, the matched road, and so the seed, counts only where the aligned road gives no fit;
``--sigma-quartiles`` then reports the aligned fits as ``direct``, whose sigma follows its correlation peak.)
"""
from __future__ import annotations

import argparse
import logging
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sequence", required=True, help="KITTI-layout sequence folder with poses")
    p.add_argument("--solvers", default="network,magsac,poselib", help="solver.method values")
    p.add_argument("--seeds", type=int, default=5, help="plane seeds per solver (0 .. N-1)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="config override for every replay")
    p.add_argument("--sigma-quartiles", action="store_true",
                   help="also: each road fit's length against the ground truth's, by quartile of "
                        "the fit's sigma (the first solver, seed 0)")
    return p.parse_args(argv)


def seeded(seed: int):
    """``ground_height_unit`` with each frame's RANSAC stream re-seeded by ``seed`` (0: as shipped)."""
    import epigraph_vo.odometry.road_plane as road_plane

    shipped = road_plane.ground_height_unit

    def ground_height_unit(x1, x2, R, t, rng=None, **kwargs):
        if seed and rng is not None:
            rng = np.random.default_rng([seed, int(rng.integers(2 ** 31))])
        return shipped(x1, x2, R, t, rng=rng, **kwargs)

    return shipped, ground_height_unit


class FitRecorder:
    """Every road fit of a replay as ``(stamp, dt, fit)``: the last fit ``_length`` made for the
    pair (keyframe at ``stamp - dt``, frame at ``stamp``), matched (``ground_height_unit``) or
    aligned (``ground_height_direct``): under ``odometry.road_direct: first`` the one it used."""

    def __init__(self):
        self.fits: list[tuple[float, float, object]] = []

    def __enter__(self):
        import epigraph_vo.odometry.road_alignment as road_alignment
        import epigraph_vo.odometry.road_plane as road_plane
        import epigraph_vo.odometry.visual_odometry as vo

        self._road_plane, self._road_alignment, self._vo = road_plane, road_alignment, vo
        self._fit, self._direct = road_plane.ground_height_unit, road_alignment.ground_height_direct
        self._length = vo.VisualOdometry._length
        last = {}

        def recorded(fit_function):
            def fit(*args, **kwargs):
                result = fit_function(*args, **kwargs)
                if result is not None:
                    last["fit"] = result
                return result
            return fit

        ground_height_unit, ground_height_direct = recorded(self._fit), recorded(self._direct)

        def _length(vo_self, matches, inl, K0, K1, estimate, dt, stamp, *rest):
            last["fit"] = None
            length = self._length(vo_self, matches, inl, K0, K1, estimate, dt, stamp, *rest)
            self.fits.append((stamp, dt, last["fit"]))
            return length

        road_plane.ground_height_unit, vo.VisualOdometry._length = ground_height_unit, _length
        road_alignment.ground_height_direct = ground_height_direct
        return self

    def __exit__(self, *exc):
        self._road_plane.ground_height_unit, self._vo.VisualOdometry._length = self._fit, self._length
        self._road_alignment.ground_height_direct = self._direct

    def errors(self, stamps: np.ndarray, centres: np.ndarray, camera_height_m: float):
        """``(fit, log(measured / true length))`` of every fit, the true length from the camera
        ``centres [N, 3]`` at the frames whose ``stamps`` are nearest the pair's two (steps under
        5 cm left out)."""
        for stamp, dt, fit in self.fits:
            if fit is None:
                continue
            j = int(np.argmin(np.abs(stamps - stamp)))
            i = int(np.argmin(np.abs(stamps - (stamp - dt))))
            true = float(np.linalg.norm(centres[j] - centres[i]))
            if true > 0.05:
                yield fit, float(np.log(camera_height_m / fit.height / true))

    def quartiles(self, seq: Path, poses: Path, camera_height_m: float) -> list[str]:
        """Per fit method and quartile of its sigma: the rms of log(measured / true length)."""
        stamps = np.loadtxt(seq / "times.txt").reshape(-1)
        gt = np.loadtxt(poses).reshape(-1, 3, 4)[:, :, 3]
        rows = [(fit.method, fit.rel_sigma, err) for fit, err in self.errors(stamps, gt, camera_height_m)]
        lines = ["| fit | sigma quartile | fits | its sigma (median) | rms log(measured / true length) |",
                 "|---|---|---|---|---|"]
        for method in sorted({r[0] for r in rows}):
            sig = np.array([r[1] for r in rows if r[0] == method])
            err = np.array([r[2] for r in rows if r[0] == method])
            err = err - np.median(err)  # the Sim(3) scale aligns the common part away
            for k, q in enumerate(np.array_split(np.argsort(sig), 4)):
                if len(q):
                    lines.append(f"| {method} | {k + 1} | {len(q)} | {np.median(sig[q]):.3f} | "
                                 f"{np.sqrt(np.mean(err[q] ** 2)):.3f} |")
        return lines


def scale_spread(run: Path, poses: Path) -> float:
    est = np.loadtxt(run / "trajectory.kitti").reshape(-1, 3, 4)
    gt = np.loadtxt(poses).reshape(-1, 3, 4)[:len(est)]
    step_est = np.linalg.norm(np.diff(est[:, :, 3], axis=0), axis=1)
    step_gt = np.linalg.norm(np.diff(gt[:, :, 3], axis=0), axis=1)
    ok = (step_gt > 0.05) & (step_est > 0)
    log_ratio = np.log(step_est[ok] / step_gt[ok])
    return float(np.std(log_ratio - np.median(log_ratio)))


def main(argv=None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    import epigraph_vo.odometry.road_plane as road_plane
    from bench_realtime import replay
    from epigraph_vo import config

    common = config.parse_overrides(args.overrides)

    seq = Path(args.sequence)
    poses = seq.parent.parent / "poses" / f"{seq.name}.txt"
    if not poses.is_file():
        print(f"bench_ground_scale: {poses}: no ground truth", file=sys.stderr)
        return 2
    print("| solver | ATE per seed [m] | median ATE [m] | per-step scale spread (median) |\n|---|---|---|---|")
    recorder = FitRecorder()
    with tempfile.TemporaryDirectory() as tmp:
        for solver in [s.strip() for s in args.solvers.split(",")]:
            ates, spreads = [], []
            for seed in range(args.seeds):
                shipped, patched = seeded(seed)
                road_plane.ground_height_unit = patched
                try:
                    out = Path(tmp) / f"{solver}-{seed}"
                    if args.sigma_quartiles and not recorder.fits and seed == 0:
                        with recorder:
                            result = replay(seq, {**common, "solver.method": solver}, out)
                    else:
                        result = replay(seq, {**common, "solver.method": solver}, out)
                finally:
                    road_plane.ground_height_unit = shipped
                ates.append(result["ate"])
                spreads.append(scale_spread(out, poses))
            print(f"| {solver} | {' / '.join(f'{a:.3f}' for a in ates)} | {np.median(ates):.3f} | "
                  f"{np.median(spreads):.3f} |", flush=True)
    if args.sigma_quartiles:
        height = config.from_dict(common).odometry.camera_height_m
        print("\n" + "\n".join(recorder.quartiles(seq, poses, height)))
    return 0


if __name__ == "__main__":
    from interruptible import run

    run(main)
