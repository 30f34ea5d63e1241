"""Renderer speed and texture: frames per second and SIFT ratio-test matches between consecutive frames.

    .venv/bin/python benchmarks/bench_render.py --frames 100 --seed 0 [--size 640 192]
        [--exposure-jitter X] [--noise SIGMA] [--workers 2]

Prints the per-frame render time (median and mean), frames per second, and the min / median /
max number of SIFT matches (4000 features, Lowe ratio 0.8) between frames i and i+1, plus the
fraction of those matches within 1 px (Sampson) of the exact ground-truth epipolar geometry, the
rotation and translation-direction errors of OpenCV's USAC_MAGSAC on them (a check that pixels and
poses agree), and the render time as a ratio of SIFT's time on the same frames.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np


def sift_counts(images, K, poses, ratio: float):
    """Per consecutive pair: match count, fraction within 1 px of the true geometry, MAGSAC++ errors."""
    import cv2

    from epigraph_vo.geometry import essential_from_relative_pose, invert, normalize_points, sampson_distance

    sift = cv2.SIFT_create(4000)
    t = time.process_time()
    features = [sift.detectAndCompute(im, None) for im in images]
    rows = []
    for i in range(len(images) - 1):
        (k0, d0), (k1, d1) = features[i], features[i + 1]
        good = [m for m, n in cv2.BFMatcher().knnMatch(d0, d1, k=2) if m.distance < ratio * n.distance]
        p0 = np.array([k0[m.queryIdx].pt for m in good]).reshape(-1, 2)
        p1 = np.array([k1[m.trainIdx].pt for m in good]).reshape(-1, 2)
        T_rel = np.linalg.inv(poses[i]) @ poses[i + 1]
        err = sampson_distance(essential_from_relative_pose(T_rel), normalize_points(p0, K),
                               normalize_points(p1, K)) * K[0, 0] ** 2
        rows.append((len(good), float(np.mean(err < 1.0)), *magsac_errors(p0, p1, K, invert(T_rel))))
    sift_cpu = (time.process_time() - t) / max(len(images) - 1, 1)
    return np.array(rows), sift_cpu


def magsac_errors(p0, p1, K, T_21):
    """DRE, DTE (degrees) of OpenCV USAC_MAGSAC + recoverPose against ``T_21`` (camera 1 to 2)."""
    import cv2

    E, mask = cv2.findEssentialMat(p0, p1, K, cv2.USAC_MAGSAC, 0.999, 1.0)
    if E is None or E.shape != (3, 3):
        return np.nan, np.nan
    _, R, t, _ = cv2.recoverPose(E, p0, p1, K, mask=mask)
    dre = np.degrees(np.arccos(np.clip((np.trace(T_21[:3, :3].T @ R) - 1) / 2, -1, 1)))
    t_gt = T_21[:3, 3] / np.linalg.norm(T_21[:3, 3])
    dte = np.degrees(np.arccos(np.clip(float(t.ravel() @ t_gt), -1, 1)))
    return dre, dte


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--size", type=int, nargs=2, default=(640, 192))
    parser.add_argument("--ratio", type=float, default=0.8)
    parser.add_argument("--exposure-jitter", type=float, default=0.0)
    parser.add_argument("--noise", type=float, default=0.0)
    parser.add_argument("--workers", type=int, default=1, help="also time the render command's parallel path")
    args = parser.parse_args()

    from epigraph_vo.data.render import StreetSequence

    t0 = time.perf_counter()
    seq = StreetSequence(args.frames, seed=args.seed, width=args.size[0], height=args.size[1],
                         exposure_jitter=args.exposure_jitter, noise=args.noise)
    setup = time.perf_counter() - t0
    images, times, cpu = [], [], []
    for i in range(len(seq)):
        t, c = time.perf_counter(), time.process_time()
        images.append(seq.image(i))
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    times, cpu = np.array(times), np.array(cpu)
    rows, sift_cpu = sift_counts(images, seq.K, seq.poses, args.ratio)
    counts, inliers, dre, dte = rows[:, 0].astype(int), rows[:, 1], rows[:, 2], rows[:, 3]
    print(f"size {args.size[0]}x{args.size[1]}, {args.frames} frames, seed {args.seed}, scene set-up {setup:.2f} s")
    print(f"render: median {1e3 * np.median(times):.1f} ms, mean {1e3 * times.mean():.1f} ms per frame "
          f"-> {1.0 / times.mean():.1f} frames/s (one process, wall clock)")
    print(f"render CPU time: median {1e3 * np.median(cpu):.1f} ms per frame -> {1.0 / np.median(cpu):.1f} frames/s "
          f"per core (load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print(f"SIFT ratio-{args.ratio} matches, consecutive frames: min {counts.min()}, "
          f"median {int(np.median(counts))}, max {counts.max()}; pairs below 300: {int(np.sum(counts < 300))}")
    if args.workers > 1:
        t = time.perf_counter()
        n = sum(1 for _ in seq.frames(args.workers))
        wall = time.perf_counter() - t
        print(f"render with {args.workers} worker processes: {n / wall:.1f} frames/s "
              f"({wall:.1f} s for {n} frames, including the workers' start-up)")
    print(f"matches within 1 px of the true epipolar geometry: min {inliers.min():.2f}, "
          f"median {np.median(inliers):.2f}")
    print(f"OpenCV USAC_MAGSAC on these matches vs ground truth: median DRE {np.nanmedian(dre):.3f} deg, "
          f"median DTE {np.nanmedian(dte):.2f} deg, DTE > 10 deg in {int(np.sum(dte > 10))} pairs")
    print(f"CPU per frame: render {1e3 * np.median(cpu):.1f} ms, SIFT extraction + matching {1e3 * sift_cpu:.1f} ms "
          f"(render / SIFT = {np.median(cpu) / sift_cpu:.2f})")


if __name__ == "__main__":
    from interruptible import run

    run(main)
