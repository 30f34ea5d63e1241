"""vo_node with the default configuration over real DDS (the default network solver, `latest`
policy): what `replay` writes for the same frames, message for message, and what a back end
reads from it: the keyframe topics, /tf, /diagnostics.

The peer publishes a frame and waits for its odometry before the next (as a camera slower than
the node would), so the default `latest` policy drops nothing and both runs see the same frames.
"""
import sys
from pathlib import Path

import numpy as np
import pytest

from ros_harness import node_session

ROOT = Path(__file__).resolve().parents[1]
SAMPLE_BAG = ROOT / "bags" / "sample_street"
N_FRAMES = 20


def tf2_msgs_missing() -> str:
    """Why tf2_msgs is not importable here ('' when it is), from the set-up's build log."""
    try:
        import tf2_msgs.msg  # noqa: F401
        return ""
    except ImportError:
        log = Path(sys.prefix) / "tf2_msgs-build.log"
        last = log.read_text().strip().splitlines()[-1:] if log.is_file() else ["never built"]
        return f"tf2_msgs was not built by `make venv` ({last[0][:120]}); see README, TF"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The node's messages for the first N_FRAMES of the sample bag, and replay's result folder."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Image

    from epigraph_vo import cli
    from epigraph_vo.data.bag import BagSequence

    tmp = tmp_path_factory.mktemp("default")
    frames = [f for _, f in zip(range(N_FRAMES), BagSequence(SAMPLE_BAG))]
    log = tmp / "vo_node.log"
    with node_session(log, []) as (_, peer, _env):  # the defaults, nothing else
        got = {"kf_image": peer.record(Image, "keyframe/image"),
               "kf_odom": peer.record(Odometry, "keyframe/odometry"),
               "kf_rel": peer.record(PoseWithCovarianceStamped, "keyframe/relative_pose"),
               "diagnostics": peer.record(DiagnosticArray, "/diagnostics")}
        if not tf2_msgs_missing():
            from tf2_msgs.msg import TFMessage
            got["tf"] = peer.record(TFMessage, "/tf")
        assert peer.wait_for_node(90.0), f"vo_node did not come up:\n{log.read_text()}"
        for i, f in enumerate(frames):
            peer.publish_frame(f.image, f.K, f.stamp)
            assert peer.wait_for(lambda: len(peer.odom) > i, timeout=60.0), log.read_text()
        peer.spin_for(1.5)  # the last keyframe messages, /tf and one more /diagnostics
    assert cli.main(["replay", str(SAMPLE_BAG), "--out", str(tmp / "replay"), "--max-frames", str(N_FRAMES)]) == 0
    return dict(got, odom=list(peer.odom), log=log, replay=tmp / "replay")


def stamp_key(msg):
    return msg.header.stamp.sec, msg.header.stamp.nanosec


def odometry_numbers(m) -> tuple:
    """Every field of a nav_msgs/Odometry (rclpy's or rosbags')."""
    p, q, t = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
    return (stamp_key(m), m.header.frame_id, m.child_frame_id, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w),
            tuple(float(v) for v in m.pose.covariance), (t.linear.x, t.linear.y, t.linear.z),
            (t.angular.x, t.angular.y, t.angular.z), tuple(float(v) for v in m.twist.covariance))


def test_the_node_and_replay_publish_identical_odometry(run):
    from rosbags.highlevel import AnyReader

    with AnyReader([run["replay"] / "odometry"]) as reader:
        replayed = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
    assert len(run["odom"]) == len(replayed) == N_FRAMES
    for node_msg, bag_msg in zip(run["odom"], replayed):
        assert odometry_numbers(node_msg) == odometry_numbers(bag_msg)
    first = np.reshape(run["odom"][0].twist.covariance, (6, 6))
    assert np.all(np.diag(first) >= 1e5)  # the first twist is unknown in both, not "perfectly known"
    last = run["odom"][-1].pose.pose.position
    assert np.hypot(last.x, last.z) > 5.0  # the default path tracked the street


def test_every_keyframe_is_published_with_its_image_and_an_odometry_stamp(run):
    import json

    n_keyframes = json.loads((run["replay"] / "timing.json").read_text())["n_keyframes"]
    odom_by_stamp = {stamp_key(m): m for m in run["odom"]}
    kf_stamps = [stamp_key(m) for m in run["kf_odom"]]
    assert len(kf_stamps) == n_keyframes >= 3 and len(set(kf_stamps)) == n_keyframes  # BA off: once each
    assert kf_stamps[0] == stamp_key(run["odom"][0])
    assert all(s in odom_by_stamp for s in kf_stamps)
    assert all(odometry_numbers(m) == odometry_numbers(odom_by_stamp[stamp_key(m)]) for m in run["kf_odom"])
    assert [stamp_key(m) for m in run["kf_image"]] == kf_stamps
    assert all(m.encoding == "mono8" and m.width == 640 for m in run["kf_image"])


def test_relative_poses_link_each_keyframe_to_the_previous_one(run):
    from epigraph_vo.geometry import invert
    from epigraph_vo.ros.conversions import pose_from_msg

    kfs, rels = run["kf_odom"], run["kf_rel"]
    assert len(rels) == len(kfs) - 1  # the first keyframe of a trajectory has no predecessor
    for previous, new, rel in zip(kfs, kfs[1:], rels):
        assert stamp_key(rel) == stamp_key(previous) and rel.header.frame_id == "base_link"
        expected = invert(pose_from_msg(previous.pose.pose)) @ pose_from_msg(new.pose.pose)
        np.testing.assert_allclose(pose_from_msg(rel.pose.pose), expected, atol=1e-6)
        cov = np.reshape(rel.pose.covariance, (6, 6))
        assert np.all(np.isfinite(cov)) and np.all(np.diag(cov) > 0) and np.allclose(cov, cov.T)


def test_tf_over_dds_is_the_odometry(run):
    reason = tf2_msgs_missing()
    if reason:
        pytest.skip(reason)
    transforms = [t for m in run["tf"] for t in m.transforms]
    assert len(transforms) == N_FRAMES
    for tf, odom in zip(transforms, run["odom"]):
        assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_link")
        assert stamp_key(tf) == stamp_key(odom)
        p, r = odom.pose.pose.position, odom.pose.pose.orientation
        assert (tf.transform.translation.x, tf.transform.translation.y, tf.transform.translation.z) == (p.x, p.y, p.z)
        assert (tf.transform.rotation.x, tf.transform.rotation.w) == (r.x, r.w)


def test_diagnostics_report_tracking_with_the_default_solver(run):
    statuses = [m.status[0] for m in run["diagnostics"]]
    assert statuses and all(s.name == "vo_node: visual odometry" for s in statuses)
    last = {kv.key: kv.value for kv in statuses[-1].values}
    assert statuses[-1].level == b"\x00" and statuses[-1].message == "tracking"
    assert last["solver"] == "network" and last["tracking state"] == "tracking"
    assert int(last["frames processed"]) == N_FRAMES and int(last["frames lost"]) == 0
    assert int(last["inliers in the last pair"]) > 50
    assert last["last frame tracked by"] in ("keyframe", "previous frame")
    assert int(last["frames tracked past the keyframe and the previous frame"]) >= int(last["frames from the motion model"])
