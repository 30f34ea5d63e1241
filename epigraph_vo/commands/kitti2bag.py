"""`epigraph-vo kitti2bag`: a KITTI odometry sequence (real or rendered) as a rosbag2 bag."""
from __future__ import annotations

import argparse
import logging

NAME = "kitti2bag"
HELP = "convert a KITTI odometry sequence folder into a rosbag2 bag (ROS 2 Jazzy messages)"

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from epigraph_vo.data.bag import STORAGES

    parser.add_argument("--sequence", required=True, help="sequence folder ROOT/sequences/XX")
    parser.add_argument("--poses", help="ground-truth poses file (default: ROOT/poses/XX.txt when present)")
    parser.add_argument("--out", required=True, help="bag folder to write")
    parser.add_argument("--storage", choices=STORAGES, default=STORAGES[0], help="rosbag2 storage plugin")
    parser.add_argument("--compressed", action="store_true",
                        help="png CompressedImage on camera/image_raw/compressed instead of raw mono8")
    parser.add_argument("--camera", type=int, default=0, choices=(0, 1, 2, 3),
                        help="KITTI camera: 0 = left grey (image_0), 2 = left colour (image_2, made grey)")


def run(args: argparse.Namespace) -> int:
    from epigraph_vo.data.bag import write_camera_bag
    from epigraph_vo.data.kitti import KittiSequence

    sequence = KittiSequence(args.sequence, camera=args.camera, poses=args.poses)
    if sequence.poses is None:
        log.info("no ground truth at %s: the bag has no %s topic", sequence.poses_path, "ground_truth")
    write_camera_bag(args.out, sequence, sequence.poses, storage=args.storage, compressed=args.compressed)
    log.info("wrote %d frames to %s", len(sequence), args.out)
    return 0
