"""CPU inference time of every shipped network model at 2000 nodes, beside OpenCV's solvers.

For ``--pairs`` fresh simulated pairs of ``--matches`` matches (seed ``--seed``, never used in
training), each model's graph is built as in its training (every match a node with the shipped
``graph.tau``), then timed per pair (median over pairs, after a warm-up):

- ``network ms``: the forward pass alone (the <= 10 ms target), torch ``--threads`` threads;
- ``solve ms``: ``NetworkSolver.solve`` end to end (graph build + network + pose);
- ``batched pairs/s``: throughput of one forward over ``--batch`` graphs at once;
- the same pairs through OpenCV RANSAC and USAC_MAGSAC (``solve ms``), and each network time as a
  ratio to MAGSAC's, because the machine is shared and absolute times drift.

    .venv/bin/python benchmarks/bench_network.py --pairs 20 --threads 1
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pairs", type=int, default=20, help="simulated pairs timed per model")
    p.add_argument("--matches", type=int, default=2000, help="matches (= graph nodes) per pair")
    p.add_argument("--outliers", type=float, default=0.5, help="outlier ratio of the pairs")
    p.add_argument("--batch", type=int, default=16, help="graphs per batched forward")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    p.add_argument("--seed", type=int, default=4242, help="simulator stream (>= 1000: unseen)")
    p.add_argument("--models", default="all", help="'all' or comma-separated ARCH/HEAD names")
    return p.parse_args(argv)


def median_ms(fn, items, warmup: int = 2, clock=time.perf_counter) -> float:
    """Median milliseconds of ``fn(item)`` over ``items`` by ``clock`` (wall, or process CPU
    time: the fairer figure on a shared machine, where preemption only adds wall time)."""
    for item in items[:warmup]:
        fn(item)
    times = []
    for item in items:
        tic = clock()
        fn(item)
        times.append((clock() - tic) * 1e3)
    return statistics.median(times)


def classical_rows(pairs) -> dict[str, float]:
    from epigraph_vo.config import Config
    from epigraph_vo.solvers import make_solver
    return {s.name: median_ms(lambda p, s=s: s.solve(p.matches, p.K0, p.K1), pairs)
            for s in (make_solver(Config(), "ransac"), make_solver(Config(), "magsac"))}


def network_row(name: str, pairs, batch: int) -> dict:
    import torch
    from torch_geometric.data import Batch

    from epigraph_vo.graph import build_epipolar_graph
    from epigraph_vo import config
    from epigraph_vo.solvers.network import make_network_solver, resolve_model

    solver = make_network_solver(config.from_dict({"solver.model": name, "solver.consensus": "none"}))
    graphs = [build_epipolar_graph(p.kpts0, p.kpts1, p.K0, p.K1, solver.graph_cfg, conf=p.conf).data
              for p in pairs]
    run = lambda g: solver.model(g, nullspace=solver.head != "regression")  # noqa: E731
    with torch.inference_mode():
        net = median_ms(run, graphs)
        net_cpu = median_ms(run, graphs, clock=time.process_time)
        big = Batch.from_data_list([graphs[i % len(graphs)] for i in range(batch)])
        per_batch = median_ms(run, [big] * 5, warmup=1)
    solve = median_ms(lambda p: solver.solve(p.matches, p.K0, p.K1), pairs)
    path, _ = resolve_model(name)
    return {"model": name, "nodes": statistics.median(g.num_nodes for g in graphs),
            "network_ms": net, "network_cpu_ms": net_cpu, "solve_ms": solve, "batched_pairs_s": batch / per_batch * 1e3,
            "weights_kb": os.path.getsize(path) / 1024}


def main(argv=None) -> int:
    args = parse_args(argv)
    import torch

    from epigraph_vo.config import SimulatorConfig
    from epigraph_vo.data.simulator import make_simulator
    from epigraph_vo.solvers.network import available_models

    torch.set_num_threads(args.threads)
    sim = make_simulator(SimulatorConfig(n_matches=args.matches))
    pairs = [sim.pair(args.seed, i, outlier_ratio=args.outliers) for i in range(args.pairs)]
    names = available_models() if args.models == "all" else args.models.split(",")
    classical = classical_rows(pairs)
    rows = [network_row(n, pairs, args.batch) for n in names]
    command = " ".join([".venv/bin/python benchmarks/bench_network.py", *(argv or sys.argv[1:])])
    print(f"`{command}`: {args.pairs} pairs, {args.matches} matches, outliers {args.outliers}, "
          f"{args.threads} torch thread(s)\n")
    print("| solver | nodes | network ms (wall) | network ms (CPU) | solve ms | solve / MAGSAC | "
          f"batched pairs/s (batch {args.batch}) | weights KB |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['model']} | {r['nodes']:.0f} | {r['network_ms']:.1f} | "
              f"{r['network_cpu_ms']:.1f} | {r['solve_ms']:.1f} | "
              f"{r['solve_ms'] / classical['magsac']:.2f} | {r['batched_pairs_s']:.0f} | "
              f"{r['weights_kb']:.0f} |")
    for name, ms in classical.items():
        print(f"| {name} (OpenCV) | - | - | - | {ms:.1f} | {ms / classical['magsac']:.2f} | - | - |")
    return 0


if __name__ == "__main__":
    from interruptible import run

    run(main)
