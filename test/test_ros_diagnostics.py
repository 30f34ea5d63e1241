"""vo_node's health over real DDS: /diagnostics levels follow injected faults (lost frames, a burst
that overflows the every_frame queue, silence), the burst's odometry stays sane, BA re-publishes
refined keyframes with their stamps, and the parameters that shape the interface (image QoS,
ros.publish_tf: false) do what they say.

One node serves the module, in order: tracking (OK), black frames (WARN, lost), a 100 Hz burst
(WARN, dropping), the sample played again from its start (WARN, restarted), silence (ERROR).
"""

import numpy as np
import pytest

from ros_harness import node_session

LOST_FRAMES = 3  # ros.diagnostics_lost_frames (N)
IDLE_S = 2.0  # ros.diagnostics_idle_s (T)
QUEUE = 4  # ros.queue_frames
OK, WARN, ERROR = b"\x00", b"\x01", b"\x02"


@pytest.fixture(scope="module")
def sample():
    from pathlib import Path

    from epigraph_vo.data.bag import BagSequence, read_ground_truth

    bag = Path(__file__).resolve().parents[1] / "bags" / "sample_street"
    frames = [f for _, f in zip(range(60), BagSequence(bag))]
    return frames, read_ground_truth(bag)[1][:, :3, 3]


@pytest.fixture(scope="module")
def node(tmp_path_factory):
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    log = tmp_path_factory.mktemp("diagnostics") / "vo_node.log"
    params = ["ros.processing_policy:=every_frame", f"ros.queue_frames:={QUEUE}", "solver.method:=magsac",
              f"ros.diagnostics_lost_frames:={LOST_FRAMES}", f"ros.diagnostics_idle_s:={IDLE_S}",
              "ros.image_qos_reliability:=reliable", "ros.image_qos_depth:=100", "ros.publish_tf:=false",
              "ba.enabled:=true"]
    # a reliable camera: every image of the burst reaches the node, so its own queue must bound it
    camera = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    with node_session(log, params, image_qos=camera) as (proc, peer, _):
        peer.diagnostics = peer.record(DiagnosticArray, "/diagnostics")
        peer.keyframes = peer.record(Odometry, "keyframe/odometry")
        assert peer.wait_for_node(60.0), f"vo_node did not come up:\n{log.read_text()}"
        yield proc, peer, log


def publish(peer, frames, rate_hz):
    for f in frames:
        peer.publish_frame(f.image, f.K, f.stamp)
        peer.spin_for(1.0 / rate_hz)


def publish_in_step(peer, frames, log):
    """Each frame once the previous one's odometry arrived: a camera the node keeps up with."""
    for f in frames:
        n = len(peer.odom)
        peer.publish_frame(f.image, f.K, f.stamp)
        assert peer.wait_for(lambda: len(peer.odom) > n, timeout=30.0), log.read_text()


def statuses_since(peer, start: int):
    return [m.status[0] for m in peer.diagnostics[start:]]


def wait_for_level(peer, start: int, level: bytes, timeout: float = 10.0):
    """The first status at ``level`` reported after ``start``, or None."""
    peer.wait_for(lambda: any(s.level == level for s in statuses_since(peer, start)), timeout)
    return next((s for s in statuses_since(peer, start) if s.level == level), None)


def stamp_s(m) -> float:
    return m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec


def test_health_levels_from_snapshots():
    from epigraph_vo.ros.diagnostics import ERROR as E, OK as O, WARN as W, Snapshot, health

    before = Snapshot(processed=10, at=100.0, last_processed=99.9)
    assert health(Snapshot(processed=20, at=101.0, last_processed=100.9), before, 3, 2.0) == (O, "tracking")
    level, message = health(Snapshot(processed=20, lost_in_a_row=3, at=101.0, last_processed=100.9), before, 3, 2.0)
    assert level == W and message == "tracking lost for 3 frames"
    level, message = health(Snapshot(processed=20, dropped_stamp=1, at=101.0, last_processed=100.9), before, 3, 2.0)
    assert level == W and message.startswith("dropping frames: 1")
    skipped = Snapshot(processed=20, dropped_queue=5, at=101.0, last_processed=100.9)
    assert health(skipped, before, 3, 2.0)[0] == W  # every_frame: a full queue is a fault
    assert health(skipped, before, 3, 2.0, queue_drops_warn=False) == (O, "tracking")  # latest: the policy
    level, message = health(Snapshot(processed=20, lost_in_a_row=9, at=103.0, last_processed=100.9), before, 3, 2.0)
    assert level == E and message.startswith("no frame processed for 2.1 s")


def test_unusable_images_warn_with_their_reason_and_explain_an_error():
    from epigraph_vo.ros.diagnostics import WARN as W, ERROR as E, Snapshot, health, key_values

    before = Snapshot(processed=20, skipped=2, last_skipped="old", at=100.0, last_processed=99.9)
    why = "image encoding '32FC1' is not supported (use mono8, ...)"
    now = Snapshot(processed=21, skipped=5, last_skipped=why, at=101.0, last_processed=100.9)
    assert health(now, before, 3, 2.0) == (W, f"skipping images: 3 since the last report ({why})")
    idle = Snapshot(processed=20, received=40, skipped=22, last_skipped=why, at=105.0, last_processed=100.0)
    level, message = health(idle, before, 3, 2.0)
    assert level == E and message.endswith(f"; images skipped: {why}")
    never = Snapshot(received=30, skipped=30, last_skipped=why, at=105.0, last_processed=100.0)
    assert health(never, Snapshot(), 3, 2.0)[1] == f"no frame processed for 5.0 s (images unusable); images skipped: {why}"
    values = dict(key_values(now, before, "magsac", False))
    assert values["images skipped (unusable)"] == "5" and values["last image skipped because"] == why


def test_the_fallbacks_and_the_motion_model_are_counted_from_each_estimates_tracking_step():
    from epigraph_vo.odometry.estimate import OdometryEstimate
    from epigraph_vo.ros.diagnostics import FrontendStats, key_values

    stats = FrontendStats()
    before = stats.snapshot()
    for step in ("first frame", "keyframe", "previous frame", "guided", "runner-up", "predicted motion",
                 "predicted motion", "lost", "keyframe"):
        stats.processed(OdometryEstimate(0.0, np.eye(4), np.eye(6), np.eye(4), lost=step == "lost",
                                         tracked_by=step), 1.0, float("nan"))
    values = dict(key_values(stats.snapshot(), before, "network", ba=False))
    assert values["frames tracked past the keyframe and the previous frame"] == "4"
    assert values["frames from the motion model"] == "2" and values["frames lost"] == "1"
    assert values["last frame tracked by"] == "keyframe"


def test_the_interface_parameters_hold(node):
    from rclpy.qos import ReliabilityPolicy

    proc, peer, log = node
    (sub,) = peer.node.get_subscriptions_info_by_topic("camera/image_raw")
    assert sub.node_name == "vo_node" and sub.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert peer.node.count_publishers("/tf") == 0  # ros.publish_tf: false
    assert peer.node.count_publishers("/diagnostics") == 1


def test_tracking_is_ok_and_ba_republishes_refined_keyframes(node, sample):
    proc, peer, log = node
    frames, _ = sample
    start = len(peer.diagnostics)
    publish_in_step(peer, frames[:25], log)
    peer.spin_for(1.5)  # a report after the last frame
    ok = statuses_since(peer, start)[-1]
    assert ok.level == OK and ok.message == "tracking", [s.message for s in statuses_since(peer, start)]
    values = {kv.key: kv.value for kv in ok.values}
    assert values["solver"] == "magsac" and np.isfinite(float(values["BA window time (ms)"]))
    # a refined keyframe comes again, with the stamp it had, a stamp of published odometry
    stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in peer.keyframes]
    again = {s for s in stamps if stamps.count(s) > 1}
    assert again and again <= {(m.header.stamp.sec, m.header.stamp.nanosec) for m in peer.odom}


def test_lost_frames_warn_after_n_in_a_row(node, sample):
    proc, peer, log = node
    frames, _ = sample
    start = len(peer.diagnostics)
    black = [f._replace(image=np.zeros_like(f.image)) for f in frames[25:30]]
    publish_in_step(peer, black, log)
    warn = wait_for_level(peer, start, WARN)
    assert warn is not None and warn.message.startswith("tracking lost for"), log.read_text()
    assert int(warn.message.split()[3]) >= LOST_FRAMES
    publish_in_step(peer, frames[30:36], log)
    back = len(peer.diagnostics)
    assert wait_for_level(peer, back, OK) is not None  # tracking again


def test_a_burst_is_bounded_by_the_queue_and_the_odometry_stays_sane(node, sample):
    proc, peer, log = node
    frames, truth = sample
    start, before = len(peer.diagnostics), len(peer.odom)
    publish(peer, frames[36:60], 100.0)  # 10x the camera rate, stamps as captured
    peer.wait_for(lambda: False, timeout=3.0)
    warn = wait_for_level(peer, start, WARN)
    assert warn is not None and warn.message.startswith("dropping frames"), [s.message for s in statuses_since(peer, start)]
    assert "ros.queue_frames" in log.read_text()
    burst = peer.odom[before:]
    assert 2 <= len(burst) < 24  # some processed, the rest dropped: memory and latency stay bounded
    index = {round(f.stamp, 6): 36 + i for i, f in enumerate(frames[36:60])}
    stamps = [stamp_s(m) for m in burst]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    for a, b in zip(burst, burst[1:]):
        step = np.linalg.norm([b.pose.pose.position.x - a.pose.pose.position.x,
                               b.pose.pose.position.y - a.pose.pose.position.y,
                               b.pose.pose.position.z - a.pose.pose.position.z])
        true = np.linalg.norm(truth[index[round(stamp_s(b), 6)]] - truth[index[round(stamp_s(a), 6)]])
        assert step <= 3.0 * true + 1e-6, (stamp_s(b), step, true)


def test_a_looped_bag_restarts_the_trajectory_and_says_so(node, sample):
    """`ros2 bag play --loop`: the stamps start again. The node starts a new trajectory at the
    origin (its path too) instead of dropping the whole next loop as stale, and /diagnostics says why."""
    proc, peer, log = node
    frames, truth = sample
    start, before = len(peer.diagnostics), len(peer.odom)
    peer.publish_frame(frames[0].image, frames[0].K, frames[0].stamp)  # seconds before the last frame: held as stale
    peer.spin_for(0.5)
    publish_in_step(peer, frames[1:12], log)  # the next frame confirms another stream
    loop = peer.odom[before:]
    assert [stamp_s(m) for m in loop] == pytest.approx([f.stamp for f in frames[1:12]], abs=1e-6)
    first = loop[0].pose.pose.position
    assert np.linalg.norm([first.x, first.y, first.z]) < 1e-9, log.read_text()
    for i, (a, b) in enumerate(zip(loop, loop[1:]), start=1):
        step = np.linalg.norm([b.pose.pose.position.x - a.pose.pose.position.x,
                               b.pose.pose.position.y - a.pose.pose.position.y,
                               b.pose.pose.position.z - a.pose.pose.position.z])
        assert step <= 3.0 * np.linalg.norm(truth[i + 1] - truth[i]) + 1e-6, (i, step)
    peer.wait_for(lambda: len(peer.paths) and len(peer.paths[-1].poses) == 11, timeout=5.0)
    assert len(peer.paths[-1].poses) == 11  # the path starts again with the trajectory
    # the stale frame's own report may come first ("dropping frames"): look for the restart's
    restarted = lambda: [s for s in statuses_since(peer, start) if s.message.startswith("trajectory restarted")]
    peer.wait_for(lambda: restarted(), timeout=10.0)
    assert restarted(), ([s.message for s in statuses_since(peer, start)], log.read_text())
    warn = restarted()[0]
    assert warn.level == WARN and {kv.key: kv.value for kv in warn.values}["trajectories restarted (stamps jumped back)"] == "1"
    assert "stamps jumped back" in log.read_text()


def test_silence_is_an_error_after_t_seconds(node):
    proc, peer, log = node
    start = len(peer.diagnostics)
    error = wait_for_level(peer, start, ERROR, timeout=IDLE_S + 5.0)
    assert error is not None and error.message.startswith("no frame processed for")
    values = {kv.key: kv.value for kv in error.values}
    assert int(values["frames dropped (queue full)"]) > 0 and int(values["frames lost"]) >= LOST_FRAMES
    assert proc.poll() is None
