"""`epigraph-vo render`: a procedural street drive written in the KITTI odometry layout."""
from __future__ import annotations

import argparse
import logging
import os

NAME = "render"
HELP = "render a procedural street sequence (KITTI odometry layout, exact ground truth)"

log = logging.getLogger(__name__)

WORKERS = min(2, os.cpu_count() or 1)  # frames are independent: one process per core
PARALLEL_FROM = 50  # frames; below this a worker's start-up costs more than it saves


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, help="dataset root: writes OUT/sequences/XX and OUT/poses/XX.txt")
    parser.add_argument("--frames", type=int, required=True, help="number of frames (10 Hz, about 1 m apart)")
    parser.add_argument("--seed", type=int, default=0, help="scene, motion and noise seed")
    parser.add_argument("--size", type=int, nargs=2, default=(640, 192), metavar=("W", "H"),
                        help="image size in pixels")
    parser.add_argument("--exposure-jitter", type=float, default=0.0, metavar="X",
                        help="per-frame gain drawn from [1-X, 1+X]")
    parser.add_argument("--noise", type=float, default=0.0, metavar="SIGMA",
                        help="Gaussian sensor noise, grey levels")
    parser.add_argument("--sequence", default="00", help="sequence name XX")
    parser.add_argument("--force", action="store_true", help="replace OUT if it exists")
    parser.add_argument("--workers", type=int, default=0,
                        help=f"rendering processes (default 0: {WORKERS} from {PARALLEL_FROM} frames, else 1)")


def run(args: argparse.Namespace) -> int:
    from epigraph_vo.data.render import StreetSequence
    from epigraph_vo.data.kitti_writer import write_kitti_sequence

    width, height = args.size
    sequence = StreetSequence(args.frames, seed=args.seed, width=width, height=height,
                              exposure_jitter=args.exposure_jitter, noise=args.noise)
    workers = args.workers or (WORKERS if args.frames >= PARALLEL_FROM else 1)
    seq_dir = write_kitti_sequence(args.out, sequence.frames(workers), name=args.sequence,
                                   poses=sequence.poses, overwrite=args.force, total=len(sequence))
    log.info("wrote %d frames to %s", len(sequence), seq_dir)
    return 0
