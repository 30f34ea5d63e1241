"""Real time at KITTI's size (issue 15): frame time and ATE of frontend options, against full-resolution
SIFT + MAGSAC++ in the same run.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_realtime.py \\
        [--kitti /work/shared/data/kitti01/sequences/01] [--frames 100] [--seeds 42,7] [--options all]

Sequences: real KITTI frames (``--kitti``, 1241x376, with ground truth; validation only: nothing is
tuned on it) and drives rendered at 1241x376 (``--frames``, one per seed of ``--seeds``: the
tuning set). Each option is a set of
config overrides on the defaults, replayed with the default solver and with MAGSAC++ through
``OdometryPipeline`` (what ``replay`` runs). Per row: the frame time (``frame``: reading the image
plus the core, i.e. the period at which poses come out; median and p90), the process CPU time per
frame (all threads; median), the Sim(3) ATE, and each as a ratio to full-resolution SIFT +
MAGSAC++ replayed on the same sequence in the same run (the machine is shared: ratios and CPU
time drift less than wall-clock milliseconds). ``ATE / full`` compares with full-size SIFT
under the same solver: the accuracy an option gives up. The load average is printed per sequence.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KITTI = Path("/work/shared/data/kitti01/sequences/01")  # the project machines' copy

# name -> overrides; "full" is the reference frontend (SIFT on the full-size frame)
OPTIONS = {
    "full": {"matcher.max_side": 0},
    "sift max_side 960": {"matcher.max_side": 960},
    "sift max_side 800": {"matcher.max_side": 800},
    "sift max_side 640": {"matcher.max_side": 640},
    "sift max_side 512": {"matcher.max_side": 512},
    "sift max_side 400": {"matcher.max_side": 400},
    "sift 1000 features": {"matcher.max_side": 0, "matcher.sift_features": 1000},
    "orb": {"matcher.name": "orb", "matcher.max_side": 0},
    "orb max_side 800": {"matcher.name": "orb", "matcher.max_side": 800},
    "xfeat max_side 640": {"matcher.name": "xfeat", "matcher.max_side": 640, "matcher.device": "cpu"},
    "xfeat 1024 max_side 640": {"matcher.name": "xfeat", "matcher.max_side": 640, "matcher.device": "cpu",
                                "matcher.xfeat_top_k": 1024},
    "sift max_side 640 + overlap": {"matcher.max_side": 640, "odometry.overlap": True},
    "full + overlap": {"matcher.max_side": 0, "odometry.overlap": True},
}
REFERENCE_SOLVER = "magsac"


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--kitti", default=str(KITTI), help="KITTI sequence folder (skipped if missing)")
    p.add_argument("--frames", type=int, default=100, help="frames of the rendered drive (0: none)")
    p.add_argument("--seeds", default="42,7", help="comma-separated seeds: one rendered drive each")
    p.add_argument("--options", default="all", help="'all' or comma-separated names of OPTIONS")
    p.add_argument("--solvers", default="default,magsac",
                   help="'default' is the config's solver.method")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="config override for every replay")
    return p.parse_args(argv)


def render(frames: int, seed: int, out: Path) -> Path:
    from epigraph_vo import cli

    if cli.main(["render", "--out", str(out), "--frames", str(frames), "--seed", str(seed),
                 "--size", "1241", "376"]) != 0:
        raise SystemExit("render failed")
    return out / "sequences" / "00"


class CpuClocked:
    """The frames, with the process CPU time (all threads) spent between handing out two of them:
    the CPU cost of a frame, which other jobs on the machine inflate far less than the wall time."""

    def __init__(self, frames):
        self.frames, self.cpu_ms = frames, []

    def __len__(self) -> int:
        return len(self.frames)

    def __iter__(self):
        tic = time.process_time()
        for frame in self.frames:
            yield frame
            now = time.process_time()
            self.cpu_ms.append(1e3 * (now - tic))
            tic = now


def replay(source: Path, overrides: dict, out: Path) -> dict:
    import numpy as np

    from epigraph_vo import config
    from epigraph_vo.commands.replay import load_sequence
    from epigraph_vo.apps.pipeline import OdometryPipeline

    cfg = config.from_dict(overrides)
    frames, gt = load_sequence(str(source), cfg)
    clocked = CpuClocked(frames)
    result = OdometryPipeline(clocked, cfg, out, gt=gt, progress=False).run()
    summary = result.timing["summary_ms"]
    return {"frame_med": summary["frame"]["median"], "frame_p90": summary["frame"]["p90"],
            "cpu_med": float(np.median(clocked.cpu_ms[1:])),  # the first frame only initializes
            "ate": result.metrics["ate_rmse"] if result.metrics else float("nan"),
            "lost": result.n_lost, "n": len(result.poses)}


def rows_for(source: Path, names: list[str], solvers: list[str], common: dict, tmp: Path):
    """Every (option, solver) on one sequence; the reference first, so its figures divide the rest."""
    from epigraph_vo import config
    from tqdm import tqdm

    default_solver = config.from_dict(common).solver.method
    runs = [("full", REFERENCE_SOLVER)] + [(n, s) for n in names for s in solvers
                                           if (n, s) != ("full", REFERENCE_SOLVER)]
    out = {}
    for i, (name, solver) in enumerate(tqdm(runs, desc=source.name, file=sys.stderr)):
        method = default_solver if solver == "default" else solver
        overrides = {**common, **OPTIONS[name], "solver.method": method}
        out[(name, method)] = replay(source, overrides, tmp / f"{source.parent.parent.name}-run{i}")  # one per sequence
    return out


HEADER = ("| sequence | option | solver | frame ms median | frame ms p90 | Hz (median) | CPU ms / frame "
          "| ATE [m] | lost | frame / ref | CPU / ref | ATE / ref | ATE / full |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|")


def table_rows(label: str, rows: dict) -> list[str]:
    ref = rows[("full", REFERENCE_SOLVER)]
    lines = []
    for (name, solver), r in rows.items():
        full = rows.get(("full", solver), r)
        lines.append(f"| {label} | {name} | {solver} | {r['frame_med']:.1f} | {r['frame_p90']:.1f} | "
                     f"{1e3 / r['frame_med']:.1f} | {r['cpu_med']:.1f} | {r['ate']:.3f} | {r['lost']} | "
                     f"{r['frame_med'] / ref['frame_med']:.2f} | {r['cpu_med'] / ref['cpu_med']:.2f} | "
                     f"{r['ate'] / ref['ate']:.2f} | "
                     f"{r['ate'] / full['ate']:.2f} |")
    return lines


def main(argv=None) -> int:
    args = parse_args(argv)
    import logging

    from epigraph_vo import config

    logging.basicConfig(level=logging.ERROR)
    names = list(OPTIONS) if args.options == "all" else [n.strip() for n in args.options.split(",")]
    unknown = [n for n in names if n not in OPTIONS]
    if unknown:
        print(f"bench_realtime: unknown option(s) {unknown} (known: {', '.join(OPTIONS)})", file=sys.stderr)
        return 2
    common = config.parse_overrides(args.overrides)
    solvers = [s.strip() for s in args.solvers.split(",")]
    t0 = time.time()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sources = {}
        if Path(args.kitti).is_dir():
            sources[f"KITTI {Path(args.kitti).name}"] = Path(args.kitti)
        for seed in [int(v) for v in args.seeds.split(",") if v.strip()] if args.frames > 0 else []:
            sources[f"rendered s{seed}"] = render(args.frames, seed, tmp / f"render{seed}")
        lines, notes = [HEADER], []
        for label, source in sources.items():
            before = os.getloadavg()[0]
            lines += table_rows(label, rows_for(source, names, solvers, common, tmp))
            notes.append(f"- {label}: {source.name if 'KITTI' in label else f'{args.frames} frames'}, "
                         f"load average {before:.1f} before, {os.getloadavg()[0]:.1f} after")
        print("\n".join(lines + [""] + notes), flush=True)
    print(f"(bench_realtime: {time.time() - t0:.0f} s, {os.cpu_count()} cores)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    from interruptible import run

    run(main)
