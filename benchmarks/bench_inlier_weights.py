"""The network's inlier weights against the ground truth's inliers, on cached pairs, per spacing.

Do the weights learned on rendered and simulated pairs still tell inliers from outliers on real
images? Each match is labelled by the training's own rule (``train.data.inlier_tau``: Sampson
distance under the true ``E``, :func:`epigraph_vo.data.pairs.gt_inliers`). Per spacing ``d``:

- ``ROC AUC``: the probability that a random inlier weighs more than a random outlier, the median
  over the pairs that have both (1 ranks perfectly, 0.5 is chance);
- precision and recall of the matches the network trusts (weight >= 0.5, the consensus'
  ``TRUSTED``), pooled over the pairs, against PoseLib's own inliers on the same matches
  (Sampson error below ``solver.threshold_px``), the classical reference.

    .venv/bin/epigraph-vo cache-pairs --sequence ../shared/data/kitti01/sequences/01 \\
        --spacing 0.1,0.5,1.0 --out out/data/kitti01_pairs.npz
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_inlier_weights.py \\
        --pairs out/data/kitti01_pairs.npz
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pairs", required=True, help="cached pairs (.npz or folder of shards)")
    p.add_argument("--model", default="gcn3gat/nullspace", help="ARCH/nullspace name or checkpoint")
    p.add_argument("--stride", type=int, default=1, help="use every N-th pair of each spacing")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    p.add_argument("--json", action="store_true", help="also print the rows as one JSON line")
    return p.parse_args(argv)


def roc_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """The Mann-Whitney ROC AUC of ``scores`` for the boolean ``labels`` (ties count half);
    NaN where one class is empty."""
    from scipy.stats import rankdata

    pos, n = int(labels.sum()), len(labels)
    if pos == 0 or pos == n:
        return float("nan")
    ranks = rankdata(scores)
    return float((ranks[labels].sum() - pos * (pos + 1) / 2) / (pos * (n - pos)))


def precision_recall(predicted: np.ndarray, labels: np.ndarray) -> tuple[float, float]:
    """Pooled ``(precision, recall)`` of the boolean ``predicted`` for ``labels`` (NaN where
    undefined)."""
    tp = float((predicted & labels).sum())
    return (tp / predicted.sum() if predicted.any() else float("nan"),
            tp / labels.sum() if labels.any() else float("nan"))


def main(argv=None) -> int:
    args = parse_args(argv)
    import dataclasses

    import torch
    from tqdm import tqdm

    from epigraph_vo import config
    from epigraph_vo.apps.pair_benchmark import pairs_by_spacing
    from epigraph_vo.data.pairs import gt_inliers, load_pairs
    from epigraph_vo.errors import EpigraphError
    from epigraph_vo.solvers import make_solver
    from epigraph_vo.solvers.consensus import TRUSTED, sampson_px
    from epigraph_vo.geometry import mean_focal, normalize_points

    torch.set_num_threads(args.threads)
    try:
        pairs = load_pairs(args.pairs)
    except EpigraphError as exc:
        print(f"bench_inlier_weights: {exc}", file=sys.stderr)
        return 2
    cfg = config.load(None)
    tau = config.TrainConfig().data.inlier_tau
    network = make_solver(dataclasses.replace(
        cfg, solver=dataclasses.replace(cfg.solver, method="network", model=args.model)))
    poselib = make_solver(cfg, "poselib")
    by_d = pairs_by_spacing(pairs, args.stride)
    rows = []
    with tqdm(total=sum(len(v) for v in by_d.values()), desc="pairs", unit="pair") as bar:
        for d, group in by_d.items():
            aucs, labels, trusted, classical = [], [], [], []
            for pair in group:
                truth = gt_inliers(pair, tau)
                w = network.inlier_weights(pair.matches, pair.K0, pair.K1)
                est = poselib.solve(pair.matches, pair.K0, pair.K1)
                inl = np.zeros(len(w), bool)
                if est.ok:
                    x1, x2 = normalize_points(pair.kpts0, pair.K0), normalize_points(pair.kpts1, pair.K1)
                    inl = sampson_px(est.R, est.t, x1, x2, mean_focal(pair.K0, pair.K1)) < cfg.solver.threshold_px
                aucs.append(roc_auc(w, truth))
                labels.append(truth), trusted.append(w >= TRUSTED), classical.append(inl)
                bar.update(1)
            labels, trusted, classical = (np.concatenate(x) for x in (labels, trusted, classical))
            p_net, r_net = precision_recall(trusted, labels)
            p_pl, r_pl = precision_recall(classical, labels)
            rows.append({"d": d, "pairs": len(aucs), "matches": int(len(labels)),
                         "inlier_share": float(labels.mean()), "roc_auc": float(np.nanmedian(aucs)),
                         "trusted_precision": p_net, "trusted_recall": r_net,
                         "poselib_precision": p_pl, "poselib_recall": r_pl})
    print(f"{args.pairs}, {args.model}, labels: Sampson distance under the true E < {tau:g}\n")
    print("| spacing | pairs | inlier share | ROC AUC (median) | trusted: precision / recall | "
          "PoseLib inliers: precision / recall |\n|---|---|---|---|---|---|")
    for r in rows:
        print(f"| d={r['d']} | {r['pairs']} | {100 * r['inlier_share']:.0f} % | {r['roc_auc']:.3f} | "
              f"{r['trusted_precision']:.3f} / {r['trusted_recall']:.3f} | "
              f"{r['poselib_precision']:.3f} / {r['poselib_recall']:.3f} |")
    if args.json:
        print(json.dumps({"pairs": args.pairs, "model": args.model, "inlier_tau": tau, "results": rows}))
    return 0


if __name__ == "__main__":
    from interruptible import run

    run(main)
