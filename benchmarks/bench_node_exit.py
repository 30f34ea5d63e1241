"""Whether a vo_node refused at start-up always exits: bad parameters, many nodes at once.

    .venv/bin/python benchmarks/bench_node_exit.py [--rounds 300] [--timeout 60]

Each round starts one ``vo_node`` per bad parameter below, all at once on one private DDS domain
(as ``test_ros_parameters.py`` does), and waits for each to exit. A node that has not exited
``--timeout`` seconds after its round started is counted as hung and killed. Started together,
the nodes discover each other while each one is refused; Fast DDS 2.14 can then spin for ever
deleting a participant (eProsima/Fast-DDS#6513), so the refused node ends its process without
tearing the middleware down (``epigraph_vo.ros.run``). Prints the hung processes, those with an
exit code other than 2 or more than one line on stderr, and the counts.
"""
from __future__ import annotations

import argparse
import random
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

BAD = ("graph.k:=abc", "ros.base_to_camera:=[1.0, 2.0]", "odometry.scale_policy:=bogus",
       "solver.method:=bogus", "ros.processing_policy:=bogus", "ros.image_qos_reliability:=bogus",
       "ros.queue_frames:=0", "matcher.name:=bogus", "odometry.max_gap_s:=-1.0")


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=300, help="rounds of len(BAD) nodes at once")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds a round's nodes get to exit")
    return p.parse_args(argv)


def one_round(timeout: float) -> tuple[int, list[str]]:
    """``(hung, problems)`` of one round: the nodes that did not exit in time, and a line for
    each node that hung or exited otherwise than with code 2 and one line on stderr."""
    from epigraph_vo.ros.launch import ros_env

    env = ros_env(random.randint(1, 200))
    procs = {p: subprocess.Popen([sys.executable, "-m", "epigraph_vo.ros.vo_node", "--ros-args", "-p", p],
                                 env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for p in BAD}
    deadline, hung, problems = time.monotonic() + timeout, 0, []
    for param, proc in procs.items():
        try:
            _, err = proc.communicate(timeout=max(deadline - time.monotonic(), 0.1))
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
            hung += 1
            problems.append(f"{param}: hung")
            continue
        if proc.returncode != 2 or len(err.strip().splitlines()) != 1:
            problems.append(f"{param}: exit {proc.returncode}, stderr {err.strip()[-200:]!r}")
    return hung, problems


def main(argv=None) -> int:
    args = parse_args(argv)
    from tqdm import tqdm

    hung = bad = 0
    for _ in tqdm(range(args.rounds), desc="rounds", unit="round"):
        n, problems = one_round(args.timeout)
        hung, bad = hung + n, bad + len(problems)
        for line in problems:
            tqdm.write(line)
    print(f"{args.rounds * len(BAD)} nodes in {args.rounds} rounds of {len(BAD)}: "
          f"{hung} hung, {bad} not one line and exit 2")
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    from interruptible import run
    run(main)
