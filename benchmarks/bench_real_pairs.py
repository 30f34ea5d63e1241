"""Every solver on the same cached real pairs (``epigraph-vo cache-pairs``), per frame spacing.

The pairs carry the matcher's matches and the sequence's ground truth; each solver sees exactly
the same matches. Rows per spacing ``d`` (frames between the two images): median DRE, DTE and
max(DRE, DTE), success rate (max < 5 deg), AUC, time per pair; a failed estimate counts as
180 deg. The condensed table gives median max(DRE, DTE) (success rate) per solver and spacing;
the paired one compares each network row with the best classical solver on the same pairs
(``pair_benchmark.paired_comparison``: better / tied / worse, the geometric mean ratio of the
errors, and the difference of medians with its bootstrap interval).

    .venv/bin/epigraph-vo cache-pairs --sequence ../shared/data/kitti01/sequences/01 \\
        --spacing 0.1,0.5,1.0 --out out/kitti01_pairs.npz
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_real_pairs.py --pairs out/kitti01_pairs.npz
"""
from __future__ import annotations

import argparse
import json
import sys


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pairs", required=True, help="cached pairs (.npz or folder of shards)")
    p.add_argument("--models", default="all",
                   help="'all' or comma-separated solver names (as bench-pairs' --models)")
    p.add_argument("--stride", type=int, default=1, help="use every N-th pair of each spacing")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    p.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                   help="config overrides for every solver, e.g. solver.consensus_prior=1.0")
    p.add_argument("--json", action="store_true", help="also print the rows as one JSON line")
    return p.parse_args(argv)


def groups_by_spacing(pairs: list, stride: int) -> dict[str, list]:
    """``{"d=N": pairs}`` in increasing ``N`` (``info["d"]``, frames apart), every stride-th."""
    from epigraph_vo.apps.pair_benchmark import pairs_by_spacing

    return {f"d={d}": group for d, group in pairs_by_spacing(pairs, stride).items()}


def condensed(rows: list[dict]) -> str:
    groups = list(dict.fromkeys(r["group"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    cell = {(r["group"], r["method"]): r for r in rows}
    lines = ["| method | " + " | ".join(groups) + " |", "|---|" + "---|" * len(groups)]
    for m in methods:
        lines.append(f"| {m} | " + " | ".join(
            f"{cell[(g, m)]['median_max_deg']:.2f} ({100 * cell[(g, m)]['success_rate']:.0f} %)"
            for g in groups) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    args = parse_args(argv)
    import torch
    from tqdm import tqdm

    from epigraph_vo import config
    from epigraph_vo.data.pairs import load_pairs
    from epigraph_vo.apps.pair_benchmark import (markdown_table, paired_rows, paired_table,
                                                run_benchmark, select_solvers)

    from epigraph_vo.errors import EpigraphError

    torch.set_num_threads(args.threads)
    try:
        groups = groups_by_spacing(load_pairs(args.pairs), args.stride)
    except EpigraphError as exc:
        print(f"bench_real_pairs: {exc}", file=sys.stderr)
        return 2
    solvers = select_solvers(config.load(None, config.parse_overrides(args.set)), args.models)
    with tqdm(total=sum(len(g) for g in groups.values()), desc="pairs", unit="pair") as bar:
        per_pair: dict = {}
        rows = run_benchmark(solvers, groups, progress=bar.update, per_pair=per_pair)
    paired = paired_rows(rows, per_pair)
    print(f"{args.pairs}: " + ", ".join(f"{g}: {len(p)} pairs" for g, p in groups.items()) + "\n")
    print(markdown_table(rows, group_label="spacing"))
    print("\nMedian max(DRE, DTE) in degrees (success rate):\n")
    print(condensed(rows))
    if paired:
        print("\nPair by pair against the best classical solver of each spacing:\n")
        print(paired_table(paired, group_label="spacing"))
    if args.json:
        print(json.dumps({"pairs": args.pairs, "results": rows, "paired": paired}))
    return 0


if __name__ == "__main__":
    from interruptible import run

    run(main)
