"""Every shipped model and head, and the classical solvers, on the shipped models' own
validation pairs, per kind of pair.

The validation split is rebuilt exactly as training drew it (``config/train.yaml``: simulator
stream and cached pairs, 80/20 split by the torch seed), so these are held-out pairs the weights
never trained on. Each solver runs end to end (``NetworkSolver.solve``: graph, network, pose,
consensus), unlike the validation figures logged during training, which score the network on
prebuilt graphs. Groups: simulated car pairs per spacing (``sim d=N``), simulated hand-held 6-DoF
pairs (``sim 6-DoF``) and the SIFT pairs of the rendered drives per spacing (``SIFT d=N``).

    .venv/bin/python benchmarks/eval_validation.py --pairs 300
"""
from __future__ import annotations

import argparse
import sys


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default="config/train.yaml", help="the shipped training config")
    p.add_argument("--pairs", type=int, default=300, help="validation pairs used (first N)")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    p.add_argument("--models", default="all", help="'all' or comma-separated ARCH/HEAD names")
    return p.parse_args(argv)


def validation_pairs(cfg, n: int) -> list:
    from epigraph_vo.network.dataset import split, training_pairs
    pairs, _ = training_pairs(cfg.data)
    _, val = split(pairs, cfg.data.val_fraction, cfg.seed)
    return [val[i] for i in range(min(n, len(val)))]


def group_of(pair) -> str:
    """``sim d=N``, ``sim 6-DoF`` or ``SIFT d=N`` from a pair's provenance."""
    info = pair.info
    if "setting" in info:
        return "sim 6-DoF" if info["setting"] == "general" else f"sim d={info['spacing']}"
    return f"SIFT d={info.get('d', '?')}"


def grouped(pairs: list) -> dict[str, list]:
    groups: dict[str, list] = {}
    for pair in pairs:
        groups.setdefault(group_of(pair), []).append(pair)
    order = lambda g: (g.startswith("SIFT"), g.endswith("6-DoF"), int(g.split("=")[-1]) if "=" in g else 0)  # noqa: E731
    return {g: groups[g] for g in sorted(groups, key=order)}


def main(argv=None) -> int:
    args = parse_args(argv)
    import torch
    from tqdm import tqdm

    from epigraph_vo import config
    from epigraph_vo.apps.pair_benchmark import (markdown_table, network_models,
                                                       run_benchmark, select_solvers)

    from epigraph_vo.errors import EpigraphError

    torch.set_num_threads(args.threads)
    try:
        pairs = validation_pairs(config.load_train(args.config), args.pairs)
    except EpigraphError as exc:  # e.g. the training cache not built yet (config/train.yaml says how)
        print(f"eval_validation: error: {exc}", file=sys.stderr)
        return 2
    names = ["magsac", "poselib", *network_models()] if args.models == "all" else \
        args.models.split(",")
    groups = grouped(pairs)
    car = {g: p for g, p in groups.items() if not g.endswith("6-DoF")}
    free = {g: p for g, p in groups.items() if g.endswith("6-DoF")}  # not a car: no car's arc
    with tqdm(total=len(pairs), desc="validation", unit="pair") as bar:
        rows = run_benchmark(select_solvers(config.Config(), ",".join(names)), car, progress=bar.update)
        if free:
            rows += run_benchmark(select_solvers(config.Config().without_car_arc(), ",".join(names)), free,
                                  progress=bar.update)
    order = list(groups)
    rows.sort(key=lambda r: order.index(r["group"]))  # stable: the solvers' order within a group
    print(f"`.venv/bin/python benchmarks/eval_validation.py {' '.join(argv or sys.argv[1:])}`: "
          f"{len(pairs)} validation pairs: " + ", ".join(f"{g} {len(p)}" for g, p in groups.items())
          + "\n")
    print(markdown_table(rows, group_label="pairs"))
    from bench_real_pairs import condensed
    print("\nMedian max(DRE, DTE) in degrees (success rate):\n")
    print(condensed(rows))
    return 0


if __name__ == "__main__":
    from interruptible import run

    run(main)
