"""`epigraph-vo replay` (offline, no DDS) and `epigraph-vo play` (a bag over real DDS)."""
import json
import random
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from epigraph_vo import cli

SAMPLE_BAG = Path(__file__).resolve().parents[1] / "bags" / "sample_street"


def test_replay_writes_every_result_and_the_odometry_bag(tmp_path, capsys):
    from rosbags.highlevel import AnyReader

    out = tmp_path / "run"
    assert cli.main(["replay", str(SAMPLE_BAG), "--out", str(out), "--max-frames", "20",
                     "--set", "solver.method=magsac"]) == 0
    assert "ATE RMSE" in capsys.readouterr().out
    assert len((out / "trajectory.kitti").read_text().splitlines()) == 20
    tum = np.loadtxt(out / "trajectory.tum")
    assert tum.shape == (20, 8) and np.all(np.diff(tum[:, 0]) > 0)
    timing = json.loads((out / "timing.json").read_text())
    assert timing["n_frames"] == 20 and "matching" in timing["summary_ms"]
    assert "solver:\n  method: magsac" in (out / "config_used.yaml").read_text()
    assert json.loads((out / "metrics.json").read_text())["n_poses"] == 20
    with AnyReader([out / "odometry"]) as reader:
        (conn,) = reader.connections
        assert conn.topic == "odom" and conn.msgtype == "nav_msgs/msg/Odometry" and conn.msgcount == 20
        msgs = [reader.deserialize(raw, conn.msgtype) for _, _, raw in reader.messages()]
    assert {m.header.frame_id for m in msgs} == {"odom"} and {m.child_frame_id for m in msgs} == {"base_link"}
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no temporary left behind


def test_replay_of_a_bag_without_images_names_the_topics(tmp_path, capsys):
    bag = out_odometry_bag(tmp_path)
    capsys.readouterr()
    assert cli.main(["replay", str(bag), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no image topic" in err and "odom (nav_msgs/msg/Odometry)" in err
    assert not (tmp_path / "r").exists()


def out_odometry_bag(tmp_path) -> Path:
    assert cli.main(["replay", str(SAMPLE_BAG), "--out", str(tmp_path / "first"), "--max-frames", "3",
                     "--set", "solver.method=magsac"]) == 0
    return tmp_path / "first" / "odometry"


def test_play_publishes_the_bag_over_dds_with_clock(tmp_path):
    import rclpy
    from rclpy.qos import QoSProfile, qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import CameraInfo

    from epigraph_vo.ros.launch import ros_env

    env = ros_env(random.randint(1, 200))
    rclpy.init(domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("play_test")
    infos, clocks = [], []
    # sensor-data QoS, but deep: /clock's 100 Hz share this spin loop on a loaded machine
    deep_sensor_qos = QoSProfile(depth=200, reliability=qos_profile_sensor_data.reliability)
    node.create_subscription(CameraInfo, "camera/camera_info", infos.append, deep_sensor_qos)
    node.create_subscription(Clock, "/clock", clocks.append, 100)
    proc = subprocess.Popen([sys.executable, "-m", "epigraph_vo.cli", "play", str(SAMPLE_BAG), "--rate", "4",
                             "--clock", "--topics", "camera/camera_info", "--wait-for-subscribers", "20"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        end = time.monotonic() + 90
        while proc.poll() is None and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        for _ in range(20):
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
        rclpy.try_shutdown()
    output = proc.stdout.read()
    assert proc.returncode == 0, output
    assert "published 100 messages" in output
    assert len(infos) >= 90
    stamps = [c.clock.sec + 1e-9 * c.clock.nanosec for c in clocks]
    assert len(stamps) > 10 and all(b >= a for a, b in zip(stamps, stamps[1:]))


def test_play_names_the_topics_nobody_subscribed_to_when_its_wait_ends():
    from epigraph_vo.ros.launch import ros_env

    env = ros_env(random.randint(1, 200))
    done = subprocess.run([sys.executable, "-m", "epigraph_vo.cli", "play", str(SAMPLE_BAG), "--rate", "50",
                           "--wait-for-subscribers", "1"], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    warning = [line for line in (done.stdout + done.stderr).splitlines() if "no subscriber on" in line]
    assert len(warning) == 1 and "camera/image_raw" in warning[0] and "ground_truth" in warning[0], warning
    assert "after 1 s: playing anyway" in warning[0] and "published 300 messages" in done.stdout


def test_play_rejects_what_is_not_a_bag(tmp_path, capsys):
    assert cli.main(["play", str(tmp_path)]) == 2
    assert "not a rosbag2 bag" in capsys.readouterr().err
