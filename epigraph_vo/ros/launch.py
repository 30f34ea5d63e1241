"""Starting `vo_node` as a process (the `launch` package is not among the PyPI wheels).

On a full Jazzy install ``ros2 run epigraph_vo vo_node`` does the same; this is what the demo
and the tests use, on a private DDS domain so concurrent runs never see each other.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path


def ros_env(domain_id: int) -> dict:
    """The environment for a node on ``domain_id``, discoverable on this host only."""
    return dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                PYTHONUNBUFFERED="1")


def start_vo_node(domain_id: int, log_path: str | Path, params: list[str] = (),
                  module: str = "epigraph_vo.ros.vo_node", remaps: list[str] = ()) -> subprocess.Popen:
    """`vo_node --ros-args -p NAME:=VALUE ... -r FROM:=TO ...` with stdout and stderr in
    ``log_path`` (``module``: ``epigraph_vo.ros.lifecycle_node`` for `vo_lifecycle_node`)."""
    args = [sys.executable, "-m", module, "--ros-args"]
    for p in params:
        args += ["-p", p]
    for r in remaps:
        args += ["-r", r]
    with open(log_path, "w") as log:
        return subprocess.Popen(args, env=ros_env(domain_id), stdout=log, stderr=subprocess.STDOUT)


def stop(proc: subprocess.Popen, timeout: float = 15.0) -> int:
    """SIGINT (the node's clean shutdown path), then SIGKILL after ``timeout``; the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait()
