"""SIFT matching cost per frame pair, exact (bf) against FLANN search, on the shipped sample bag.

    .venv/bin/python benchmarks/bench_matching.py [--bag bags/sample_street] [--pairs 10]
        [--features 4000]

Consecutive frames of the bag (rendered street, ground truth in the bag) are matched with
``match_frames``, so each frame is described once: the figures split detection (per frame) from
the descriptor search and ratio test (per pair), as process CPU time (the fairer figure on a
shared machine), best and median over the pairs. Agreement: the share of FLANN's matches that
the exact search also returns. MAGSAC++ on the exact matches gives the yardstick ratio.
"""
from __future__ import annotations

import argparse
import itertools
import sys
import time

import numpy as np


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--bag", default="bags/sample_street")
    p.add_argument("--pairs", type=int, default=10)
    p.add_argument("--features", type=int, default=4000)
    p.add_argument("--upscale", type=float, default=1.0,
                   help="resize the frames by this factor (2: 1280x384, about KITTI's size)")
    return p.parse_args(argv)


def cpu_ms(fn):
    """``(result, CPU ms)`` of ``fn()``."""
    tic = time.process_time()
    out = fn()
    return out, (time.process_time() - tic) * 1e3


def pair_figures(frames, search: str, features: int) -> dict:
    """Per-pair search CPU ms, per-frame detection CPU ms, and the matches of each pair."""
    from epigraph_vo import config
    from epigraph_vo.matching import make_matcher
    m = make_matcher(config.from_dict({"matcher.sift_features": features, "matcher.sift_search": search,
                                       "matcher.cache_frames": len(frames)}).matcher)
    detect, match, out, kpts = [], [], [], []
    for i, frame in enumerate(frames):
        features_i, ms = cpu_ms(lambda: m.detect(i, frame.image))
        detect.append(ms)
        kpts.append(len(features_i.features.kpts))
    for i in range(len(frames) - 1):
        res, ms = cpu_ms(lambda: m.match_frames(i, frames[i].image, i + 1, frames[i + 1].image))
        match.append(ms)
        out.append(res)
    return {"detect": detect, "match": match, "matches": out, "kpts": kpts}


def agreement(a, b) -> float:
    """Share of ``b``'s matches (rounded pixel pairs) that ``a`` also has."""
    key = lambda m: {tuple(r) for r in np.round(np.hstack([m.kpts0, m.kpts1]), 2)}  # noqa: E731
    ka, kb = key(a), key(b)
    return len(ka & kb) / max(len(kb), 1)


def _scaled(frame, factor: float):
    """The frame resized by ``factor`` with its K scaled to match (pixel centres kept)."""
    if factor == 1.0:
        return frame

    import cv2
    h, w = frame.image.shape
    image = cv2.resize(frame.image, (round(w * factor), round(h * factor)), interpolation=cv2.INTER_CUBIC)
    K = frame.K.copy()
    K[:2] *= factor
    K[:2, 2] += 0.5 * (factor - 1.0)  # OpenCV pixel centres: u' = s (u + 0.5) - 0.5
    return frame._replace(image=image, K=K)


def main(argv=None) -> int:
    args = parse_args(argv)
    from tqdm import tqdm

    from epigraph_vo.data.bag import BagSequence
    from epigraph_vo.config import Config
    from epigraph_vo.solvers import make_solver
    seq = BagSequence(args.bag)
    frames = [_scaled(f, args.upscale) for f in tqdm(itertools.islice(seq, args.pairs + 1),
                                                     total=args.pairs + 1, desc="frames", file=sys.stderr)]
    bf = pair_figures(frames, "bf", args.features)
    fl = pair_figures(frames, "flann", args.features)
    K = frames[0].K
    magsac = [cpu_ms(lambda: make_solver(Config(), "magsac").solve(m, K, K))[1] for m in bf["matches"]]
    agree = [agreement(a, b) for a, b in zip(bf["matches"], fl["matches"])]
    n = [len(m) for m in bf["matches"]]
    print(f"{args.bag}: {len(frames) - 1} pairs of {frames[0].image.shape[1]}x{frames[0].image.shape[0]}, "
          f"{args.features} SIFT features asked, median {int(np.median(bf['kpts']))} detected per frame, "
          f"median {int(np.median(n))} matches per pair")
    print("| stage | CPU ms best | CPU ms median | / MAGSAC (median) |\n|---|---|---|---|")
    med_magsac = float(np.median(magsac))
    for name, values in (("detect (per frame)", bf["detect"]), ("search bf (per pair)", bf["match"]),
                         ("search flann (per pair)", fl["match"]), ("MAGSAC++ (per pair)", magsac)):
        print(f"| {name} | {min(values):.1f} | {np.median(values):.1f} | "
              f"{np.median(values) / med_magsac:.2f} |")
    print(f"FLANN matches also found by bf: median {np.median(agree) * 100:.1f} %, "
          f"min {min(agree) * 100:.1f} %")
    return 0


if __name__ == "__main__":
    from interruptible import run

    run(main)
