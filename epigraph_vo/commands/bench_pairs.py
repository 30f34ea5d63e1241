"""`epigraph-vo bench-pairs`: every pose solver on the same fresh simulated pairs, per outlier
ratio."""
from __future__ import annotations

import json
import logging

from epigraph_vo.commands._types import bounded, number_list

NAME = "bench-pairs"
HELP = ("compare the network models and heads with OpenCV RANSAC, USAC_MAGSAC and PoseLib on the same "
        "fresh simulated pairs (median DRE/DTE, success rate, pose AUC, time per pair)")
# Training streams use seeds < 1000 (TrainConfig.data.seed); this one is never trained on.
DEFAULT_SEED = 2026_12

log = logging.getLogger(__name__)


def add_arguments(parser) -> None:
    parser.add_argument("--outliers", default="0,0.3,0.5,0.7,0.9", type=number_list(0.0, 1.0, hi_open=True),
                        help="comma-separated outlier ratios in [0, 1), one group of pairs each")
    parser.add_argument("--pairs", type=bounded(int, 1), default=100, help="pairs per outlier ratio")
    parser.add_argument("--models", default="all",
                        help="'all' or comma-separated solver names: ransac, magsac, poselib and the "
                             "network's MODEL/HEAD names (e.g. gcn3gat/nullspace)")
    parser.add_argument("--seed", type=bounded(int, 0), default=DEFAULT_SEED,
                        help=f"simulator stream (default {DEFAULT_SEED}), the same for every "
                             "ratio; training uses seeds < 1000, so keep this >= 1000 for an "
                             "unseen test set")
    parser.add_argument("--config", default=None,
                        help="YAML config (solver thresholds, graph settings; simulator defaults "
                             "from SimulatorConfig)")
    parser.add_argument("--sim", dest="sim", action="append", default=[], metavar="KEY=VALUE",
                        help="override one SimulatorConfig key, e.g. --sim mode=general or "
                             "--sim spacings=[1,5,10] (value parsed as YAML; repeatable)")
    parser.add_argument("--json", action="store_true",
                        help="also print the results as one JSON object on the last line")


def run(args) -> int:
    from tqdm import tqdm

    from epigraph_vo import config
    from epigraph_vo.data.simulator import make_simulator
    from epigraph_vo.apps.pair_benchmark import (markdown_table, paired_rows, paired_table,
                                                    run_benchmark, select_solvers)

    ratios = args.outliers
    cfg = config.load(args.config)
    sim_overrides = config.parse_overrides(args.sim, "--sim")
    sim_cfg = config.from_dict(sim_overrides, config.SimulatorConfig())
    sim = make_simulator(sim_cfg)
    if sim_cfg.mode != "kitti" and cfg.odometry.max_arc_deviation_deg < 90:
        log.info("%s motion is not a car's: the consensus' arc is off (odometry.max_arc_deviation_deg: 90)",
                 sim_cfg.mode)
        cfg = cfg.without_car_arc()
    solvers = select_solvers(cfg, args.models)
    # One stream for all ratios: the same motions and scenes at every ratio, only the outliers
    # change; and the same matches for every solver and every run.
    groups = {f"{r:g}": _LazyPairs(sim, args.seed, args.pairs, r) for r in ratios}
    log.info("%d pairs x %d ratios, %d matches each, seed %d; solvers: %s", args.pairs, len(ratios),
             sim_cfg.n_matches, args.seed, ", ".join(solvers))
    with tqdm(total=args.pairs * len(ratios), desc=NAME, unit="pair") as bar:
        per_pair: dict = {}
        rows = run_benchmark(solvers, groups, progress=bar.update, per_pair=per_pair)
    paired = paired_rows(rows, per_pair)
    print(markdown_table(rows))
    if paired:
        print("\nPair by pair against the best classical solver of each ratio:\n")
        print(paired_table(paired))
    if args.json:
        print(json.dumps({"seed": args.seed, "pairs": args.pairs, "outliers": ratios,
                          "n_matches": sim_cfg.n_matches, "mode": sim_cfg.mode,
                          "sim": sim_overrides, "results": rows, "paired": paired}))
    return 0


class _LazyPairs:
    """Pairs ``sim.pair(seed, i, outlier_ratio=ratio)`` drawn one at a time (memory stays flat)."""

    def __init__(self, sim, seed: int, n: int, ratio: float):
        self.sim, self.seed, self.n, self.ratio = sim, seed, n, ratio

    def __iter__(self):
        return (self.sim.pair(self.seed, i, outlier_ratio=self.ratio) for i in range(self.n))
