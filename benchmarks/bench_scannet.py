"""Real pairs: every pose solver on SIFT matches of the ScanNet sample pairs, against MAGSAC++.

    .venv/bin/python benchmarks/bench_scannet.py [--data /work/shared/data/scannet_pairs]
        [--models all|NAME,...] [--matcher sift] [--config FILE] [--json]

``pairs_with_gt.txt``: per line ``img0 img1 rot0 rot1 K0(9) K1(9) T_0to1(16)``, row-major;
``T_0to1`` maps points from camera 0 into camera 1 (it is the ``(R, t)`` of ``X_2 = R X_1 + t``),
so the pose of camera 1 in camera 0 is its inverse. The data is not shipped with the project;
this is a benchmark only, never a test.
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import numpy as np

from epigraph_vo.errors import EpigraphError

DEFAULT_DATA = Path("/work/shared/data/scannet_pairs")
SIZE_TOLERANCE = 0.15  # a K whose principal point is this far off the image centre belongs to
#                        another resolution: scale it

log = logging.getLogger("bench_scannet")


class ScannetPairsError(EpigraphError):
    """A pairs list line or image that cannot be used."""


def parse_line(path: Path, n: int, line: str):
    """One ``pairs_with_gt.txt`` line -> ``(img0, img1, K0 [3, 3], K1 [3, 3], T_rel [4, 4])``."""
    parts = line.split()
    if len(parts) != 38:
        raise ScannetPairsError(f"{path}:{n}: expected 38 fields, got {len(parts)}")
    try:
        nums = np.array([float(x) for x in parts[2:]])
    except ValueError:
        raise ScannetPairsError(f"{path}:{n}: expected numbers after the two image names") from None
    if nums[0] != 0 or nums[1] != 0:
        raise ScannetPairsError(f"{path}:{n}: rotated images (EXIF rot) are not supported")
    K0, K1, T_0to1 = nums[2:11].reshape(3, 3), nums[11:20].reshape(3, 3), nums[20:36].reshape(4, 4)
    from epigraph_vo.geometry import invert
    return parts[0], parts[1], K0, K1, invert(T_0to1)


def fit_intrinsics(K: np.ndarray, shape: tuple[int, int], name: str) -> np.ndarray:
    """``K`` scaled to an image of ``shape = (H, W)`` when it was given for another size."""
    h, w = shape
    w0, h0 = 2 * (K[0, 2] + 0.5), 2 * (K[1, 2] + 0.5)  # the size a centred principal point implies
    if abs(w / w0 - 1) < SIZE_TOLERANCE and abs(h / h0 - 1) < SIZE_TOLERANCE:
        return K
    log.info("%s: %dx%d px but K implies about %.0fx%.0f: scaling K", name, w, h, w0, h0)
    S = np.diag([w / w0, h / h0, 1.0])
    return S @ K


def load_samples(data: Path, matcher) -> list:
    """Match every listed pair -> :class:`PairSample` s (``T_rel`` pose of camera 1 in camera 0)."""
    import cv2
    from tqdm import tqdm

    from epigraph_vo.data.pairs import PairSample

    listing = data / "pairs_with_gt.txt"
    try:
        lines = [(n, l) for n, l in enumerate(listing.read_text().splitlines(), 1) if l.strip()]
    except OSError as exc:
        raise ScannetPairsError(f"{listing}: cannot read ({exc.strerror})") from None
    samples = []
    for n, line in tqdm(lines, desc="match", unit="pair"):
        name0, name1, K0, K1, T_rel = parse_line(listing, n, line)
        imgs = [cv2.imread(str(data / name), cv2.IMREAD_GRAYSCALE) for name in (name0, name1)]
        for name, img in zip((name0, name1), imgs):
            if img is None:
                raise ScannetPairsError(f"{data / name}: unreadable image")
        m = matcher.match(imgs[0], imgs[1])
        K0, K1 = fit_intrinsics(K0, imgs[0].shape, name0), fit_intrinsics(K1, imgs[1].shape, name1)
        samples.append(PairSample(m.kpts0, m.kpts1, m.conf, K0, K1, T_rel, None,
                                  {"img0": name0, "img1": name1}))
    return samples


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--models", default="all", help="'all' or comma-separated solver names")
    parser.add_argument("--matcher", default="sift")
    parser.add_argument("--config", default=None, help="YAML config (matcher, solver settings)")
    parser.add_argument("--json", action="store_true", help="JSON object on the last line")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")

    import dataclasses

    from epigraph_vo import config
    from epigraph_vo.apps.pair_benchmark import markdown_table, run_benchmark, select_solvers
    from epigraph_vo.matching import make_matcher

    try:
        cfg = config.load(args.config).without_car_arc()  # a hand-held camera: no car's arc
        matcher = make_matcher(dataclasses.replace(cfg.matcher, name=args.matcher))
        solvers = select_solvers(cfg, args.models)
        samples = load_samples(args.data, matcher)
    except EpigraphError as exc:
        print(f"bench_scannet: error: {exc}", file=sys.stderr)
        return 2
    counts = [len(s) for s in samples]
    log.info("%d pairs, %s matches per pair: median %d, min %d", len(samples), args.matcher,
             int(np.median(counts)), min(counts))
    rows = run_benchmark(solvers, {"scannet": samples})
    print(markdown_table(rows, group_label="pairs"))
    if args.json:
        print(json.dumps({"pairs": len(samples), "matcher": args.matcher,
                          "median_matches": int(np.median(counts)), "results": rows}))
    return 0


if __name__ == "__main__":
    from interruptible import run

    run(main, "bench_scannet: interrupted")
