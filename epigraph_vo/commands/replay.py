"""`epigraph-vo replay BAG --config FILE --out DIR`: the odometry core over a bag or a dataset, offline.

Deterministic and without DDS: frames are read from the bag (or the dataset folder, any format of
:mod:`epigraph_vo.data.datasets`) in order and every one is processed. DIR receives
trajectory.kitti and trajectory.tum (one pose per image, in order), an odometry bag,
config_used.yaml and timing.json, and, when there is ground truth (the bag's ``ground_truth``,
the dataset's poses), the output of ``evaluate`` (metrics.json, metrics.txt, trajectory.png;
Sim(3) alignment).
"""
from __future__ import annotations

import logging

from epigraph_vo.commands import _dataset_args
from epigraph_vo.commands._types import bounded

NAME = "replay"
HELP = "run the odometry core over a bag offline (deterministic, no DDS) and evaluate it"

log = logging.getLogger(__name__)


def add_arguments(parser) -> None:
    parser.add_argument("bag", help="rosbag2 camera bag (see kitti2bag), or a dataset folder (see --format)")
    _dataset_args.add_format(parser)
    _dataset_args.add_intrinsics(parser)
    parser.add_argument("--config", help="YAML config or ROS 2 parameter file (default: built-in defaults)")
    parser.add_argument("--out", required=True, help="result folder (written whole at the end)")
    parser.add_argument("--force", action="store_true",
                        help="replace OUT if it exists (once the new results are complete)")
    parser.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                        help="config overrides, e.g. solver.method=ransac graph.k=8")
    parser.add_argument("--ba", action="store_true", help="enable local bundle adjustment (ba.enabled)")
    parser.add_argument("--max-frames", type=bounded(int, 0), default=0, help="only the first N frames (0: all)")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="odometry bag storage")


def load_sequence(path: str, cfg, fmt: str | None = None, K=None):
    """Frames and ``(gt_stamps, gt_poses)`` (or None) from a bag or a dataset folder.

    fmt: a dataset format (None: a bag when ``path`` holds ``metadata.yaml``, else detected).
    K: ``[3, 3]`` intrinsics in place of the bag's CameraInfo or the dataset's own.
    """
    from pathlib import Path

    from epigraph_vo.data.datasets import LOOKED_FOR, UnknownFormatError, detect_format, open_dataset

    p = Path(path)
    if not p.exists():
        raise UnknownFormatError(f"{p}: no such bag or sequence folder")
    if fmt is None and not (p / "metadata.yaml").is_file():
        try:
            fmt = detect_format(p)
        except UnknownFormatError:
            raise UnknownFormatError(f"{p}: neither a rosbag2 bag (metadata.yaml) nor a dataset folder "
                                     f"({LOOKED_FOR})") from None
    if fmt is not None:
        seq = open_dataset(p, fmt, K=K)
        return seq, seq.ground_truth
    return _load_bag(p, cfg, K)


def _load_bag(p, cfg, K):
    from epigraph_vo.data.bag import BagError, BagSequence, read_ground_truth

    frames = BagSequence(p, image_topic=cfg.ros.image_topic, camera_info_topic=cfg.ros.camera_info_topic, K=K,
                         undistort=cfg.ros.undistort)
    try:
        return frames, read_ground_truth(p)
    except BagError:
        log.info("%s has no ground truth: the trajectory is not evaluated", p)
        return frames, None


class _FirstFrames:
    """The first ``n`` frames of a sequence, with a length for the progress bar."""

    def __init__(self, frames, n: int):
        self.frames, self.n = frames, min(n, len(frames))

    def __len__(self) -> int:
        return self.n

    def __iter__(self):
        for i, frame in enumerate(self.frames):
            if i >= self.n:
                return
            yield frame


def run(args) -> int:
    from epigraph_vo import config
    from epigraph_vo.apps.pipeline import OdometryPipeline
    from epigraph_vo.files import FOLDER, check_output

    check_output(args.out, FOLDER, args.force, inputs=[args.bag])  # now, not after the whole run
    overrides = config.parse_overrides(args.set)
    if args.ba:
        overrides["ba.enabled"] = True
    cfg = config.load(args.config, overrides)
    frames, gt = load_sequence(args.bag, cfg, args.format, _dataset_args.intrinsics(args))
    if args.max_frames > 0:
        frames = _FirstFrames(frames, args.max_frames)
    result = OdometryPipeline(frames, cfg, args.out, gt=gt, bag_storage=args.storage, overwrite=args.force).run()
    print(f"{len(result.poses)} poses, {result.n_lost} lost; results in {result.out_dir}")
    if result.table:
        print(result.table)
    return 0
