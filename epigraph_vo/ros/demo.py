"""`make demo`: the main job on the bundled sample bag, over the real middleware.

1. start ``vo_node`` (a subprocess, as ``ros2 run`` would, on a private DDS domain);
2. play ``bags/sample_street`` into it with the bag player;
3. record the nav_msgs/Odometry it publishes;
4. evaluate the recorded trajectory against the bag's ground truth (Sim(3) alignment);
5. print the metrics table and write ``out/demo/``: metrics.json, metrics.txt, trajectory.png,
   trajectory.kitti/.tum, and the node's log.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SAMPLE_BAG = ROOT / "bags" / "sample_street"
IDLE_TIMEOUT_S = 20.0  # stop waiting once no odometry arrived for this long after playback


def record_while_playing(bag: Path, rate: float, n_images: int, topic: str = "odom") -> list:
    """Play ``bag`` and return the Odometry messages published on ``topic`` meanwhile."""
    import threading

    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor

    from epigraph_vo.ros.player import BagPlayer

    rclpy.init()
    received: list = []
    player = BagPlayer(bag, rate=rate, topics=["camera/image_raw", "camera/camera_info"],
                       wait_for_subscribers=60.0)
    recorder = rclpy.create_node("epigraph_vo_demo_recorder")
    recorder.create_subscription(Odometry, topic, received.append, 1000)
    executor = SingleThreadedExecutor()
    executor.add_node(recorder)
    playing = threading.Event()
    playing.set()

    def spin_while_playing() -> None:
        while playing.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)

    spin = threading.Thread(target=spin_while_playing, daemon=True)
    spin.start()
    try:
        player.play()
        last_count, last_change = -1, time.monotonic()
        while len(received) < n_images and time.monotonic() - last_change < IDLE_TIMEOUT_S:
            if len(received) != last_count:
                last_count, last_change = len(received), time.monotonic()
            time.sleep(0.1)
    finally:
        # the spin thread ends before any node is destroyed: rclpy's Executor.shutdown does not
        # wait for a spin in another thread, which would then finalize the recorder's node (and
        # the DDS participant under it) itself, mid-wait. That teardown once spun for ever in
        # Fast DDS (eProsima/Fast-DDS#6513) and hung the suite.
        playing.clear()
        spin.join()
        executor.shutdown()
        player.destroy_node()
        recorder.destroy_node()
        rclpy.try_shutdown()
    return received


def tail(path: Path, lines: int = 40) -> str:
    """The last ``lines`` lines of a text file ('' when it cannot be read)."""
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def odometry_to_camera_poses(messages, base_to_camera) -> tuple[np.ndarray, np.ndarray]:
    """Stamps and ``T_odom_cam`` from the node's base-frame odometry (its extrinsic undone)."""
    from epigraph_vo.geometry import invert
    from epigraph_vo.data.odometry_msg import extrinsic_to_T
    from epigraph_vo.ros.conversions import pose_from_msg, stamp_to_sec

    T_bc = extrinsic_to_T(base_to_camera)
    stamps = np.array([stamp_to_sec(m.header.stamp) for m in messages])
    poses = np.stack([invert(T_bc) @ pose_from_msg(m.pose.pose) @ T_bc for m in messages])
    return stamps, poses


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bag", default=str(SAMPLE_BAG))
    parser.add_argument("--out", default="out/demo")
    parser.add_argument("--rate", type=float, default=1.0, help="playback rate (1: real time, 10 Hz)")
    parser.add_argument("--param", action="append", default=[], metavar="NAME:=VALUE",
                        help="extra vo_node parameter, e.g. solver.method:=ransac")
    args = parser.parse_args(argv)

    from epigraph_vo import config
    from epigraph_vo.data.bag import BagSequence, read_ground_truth
    from epigraph_vo.evaluation import evaluate, write_kitti, write_tum
    from epigraph_vo.evaluation.plot import plot_evaluation
    from epigraph_vo.files import atomic_write_text
    from epigraph_vo.apps.pipeline import associate
    from epigraph_vo.ros.launch import ros_env, start_vo_node, stop

    bag, out = Path(args.bag), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    n_images = len(BagSequence(bag))
    gt_stamps, gt_poses = read_ground_truth(bag)
    cfg = config.load(None)
    domain = random.randint(1, 200)
    # every image of the bag, however long the node takes: the queue holds the whole bag
    params = ["ros.processing_policy:=every_frame", f"ros.queue_frames:={max(n_images, 1)}", *args.param]
    print(f"demo: vo_node <- {bag.name} ({n_images} images at {args.rate}x), ROS_DOMAIN_ID={domain}")
    os.environ.update(ros_env(domain))  # this process's player and recorder join the same domain
    node = start_vo_node(domain, out / "vo_node.log", params)
    try:
        received = record_while_playing(bag, args.rate, n_images, cfg.ros.odom_topic)
    finally:
        code = stop(node)
    print(f"demo: received {len(received)}/{n_images} odometry messages; vo_node exited with {code}")
    if code != 0:  # what went wrong, where a CI log shows it (the log file may not outlive the run)
        print(f"demo: the end of {out / 'vo_node.log'}:\n{tail(out / 'vo_node.log')}", file=sys.stderr)
    if len(received) < 2:
        print(f"demo: error: too few odometry messages; see {out / 'vo_node.log'}", file=sys.stderr)
        return 1
    stamps, poses = odometry_to_camera_poses(received, cfg.ros.base_to_camera)
    idx = associate(gt_stamps, stamps)
    if idx is None:
        print("demo: error: odometry stamps do not match the ground truth", file=sys.stderr)
        return 1
    result = evaluate(gt_poses[idx], poses, "sim3")
    # the demo's own folder: a rerun of `make demo` replaces the last demo's results
    write_kitti(out / "trajectory.kitti", poses, overwrite=True)
    write_tum(out / "trajectory.tum", stamps, poses, overwrite=True)
    metrics = dict(result.to_dict(), received=len(received), images=n_images)
    atomic_write_text(out / "metrics.json", json.dumps(metrics, indent=1), overwrite=True)
    atomic_write_text(out / "metrics.txt", result.format_table() + "\n", overwrite=True)
    plot_evaluation(result, out / "trajectory.png", title=f"vo_node on {bag.name}", overwrite=True)
    print(result.format_table())
    print(f"demo: wrote {out}/metrics.json, metrics.txt, trajectory.png, trajectory.kitti")
    return 0 if code == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
