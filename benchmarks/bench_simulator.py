"""Throughput of the correspondence simulator on one core, per mode and frame spacing.

    .venv/bin/python benchmarks/bench_simulator.py [--pairs 200] [--matches 2000] [--repeats 5]

Prints a markdown table of pairs per second after one warm-up pair, by wall clock and by the
process's CPU time (the fairer figure on a shared machine), each the best of ``--repeats`` runs
(as ``timeit`` does: other load only ever slows a run down). numpy's elementwise work is
single-threaded, so this is one core's rate.
"""
from __future__ import annotations

import argparse
import dataclasses
import time

from epigraph_vo.config import SimulatorConfig
from epigraph_vo.data.simulator import make_simulator

CASES = (("kitti", [1]), ("kitti", [1, 5, 10, 15, 20]), ("general", [1]), ("mixed", [1]))


def rate(mode: str, spacings: list[int], pairs: int, matches: int,
         repeats: int) -> tuple[float, float]:
    """Pairs per second of ``sim.pair(seed, i)``: ``(wall, cpu)``, each the best of the runs."""
    cfg = dataclasses.replace(SimulatorConfig(), mode=mode, spacings=spacings, n_matches=matches)
    sim = make_simulator(cfg)
    sim.pair(0, 0)
    best_wall = best_cpu = float("inf")
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        for i in range(pairs):
            sim.pair(1, i)
        best_wall = min(best_wall, time.perf_counter() - wall)
        best_cpu = min(best_cpu, time.process_time() - cpu)
    return pairs / best_wall, pairs / best_cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=200)
    parser.add_argument("--matches", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print("| mode | spacings (frames) | matches | pairs/s (wall) | pairs/s (CPU time) |")
    print("|---|---|---|---|---|")
    for mode, spacings in CASES:
        wall, cpu = rate(mode, spacings, args.pairs, args.matches, args.repeats)
        gaps = ",".join(map(str, spacings))
        print(f"| {mode} | {gaps} | {args.matches} | {wall:.0f} | {cpu:.0f} |")


if __name__ == "__main__":
    from interruptible import run

    run(main)
