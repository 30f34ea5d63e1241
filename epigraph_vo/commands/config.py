"""`epigraph-vo config`: print the effective configuration (defaults, a file, overrides).

``epigraph-vo config --ros > config/vo.yaml`` regenerates the node's parameter file from the one
definition in :mod:`epigraph_vo.config`, with each key's comment.
"""
from __future__ import annotations

NAME = "config"
HELP = "print the effective configuration as YAML (--ros: as a ROS 2 parameter file)"


def add_arguments(parser) -> None:
    parser.add_argument("--config", help="YAML config or ROS 2 parameter file to start from")
    parser.add_argument("--ros", action="store_true", help="write a ROS 2 parameter file (/**: ros__parameters)")


def run(args) -> int:
    from epigraph_vo import config

    print(config.render_yaml(config.load(args.config), ros=args.ros), end="")
    return 0
