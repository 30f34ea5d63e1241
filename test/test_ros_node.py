"""vo_node over the real middleware (rclpy + Fast DDS): a subprocess node, a test peer.

One node serves the whole module, in the order a robot would meet things: images before any
CameraInfo, images in an unsupported encoding or with no pixels, the sample bag's images, a burst of black frames,
and a reset. The node must survive all of it and keep publishing.
"""

import numpy as np
import pytest

from ros_harness import Peer, node_session

N_FRAMES = 40


@pytest.fixture(scope="module")
def sample_frames():
    from pathlib import Path

    from epigraph_vo.data.bag import BagSequence

    frames = BagSequence(Path(__file__).resolve().parents[1] / "bags" / "sample_street")
    return [f for _, f in zip(range(N_FRAMES + 10), frames)]


@pytest.fixture(scope="module")
def node_and_peer(tmp_path_factory):
    log = tmp_path_factory.mktemp("node") / "vo_node.log"
    # a deep image queue: a loaded CI machine can starve the executor for a second (10 images)
    params = ["ros.processing_policy:=every_frame", "ros.queue_frames:=1000", "ros.image_qos_depth:=50",
              "solver.method:=magsac"]
    with node_session(log, params) as (proc, peer, _):
        assert peer.wait_for_node(60.0), f"vo_node did not come up:\n{log.read_text()}"
        yield proc, peer, log


def publish(peer, frames, rate_hz=10.0, **kw):
    for f in frames:
        peer.publish_frame(f.image, f.K, f.stamp, **kw)
        peer.spin_for(1.0 / rate_hz)


def test_images_before_camera_info_wait_and_bad_encodings_are_skipped(node_and_peer, sample_frames):
    proc, peer, log = node_and_peer
    early = [f._replace(stamp=f.stamp - 100.0) for f in sample_frames[:3]]  # before the main run
    publish(peer, early, with_info=False)
    peer.spin_for(1.0)
    assert proc.poll() is None and peer.odom == []
    assert "waiting for camera/camera_info" in log.read_text()
    # the newest image held back while waiting is processed once the first K arrives
    f = early[-1]
    peer.info_pub.publish(peer.camera_info(f.K, f.image.shape[1], f.image.shape[0], peer.stamp(f.stamp)))
    assert peer.wait_for(lambda: len(peer.odom) >= 1, timeout=20.0), log.read_text()
    assert len(peer.odom) == 1 and peer.odom[0].header.stamp == Peer.stamp(f.stamp)
    publish(peer, [g._replace(stamp=f.stamp + 0.1 * (i + 1)) for i, g in enumerate(early)], encoding="32FC1")
    peer.spin_for(1.0)
    assert proc.poll() is None and len(peer.odom) == 1
    assert "encoding '32FC1'" in log.read_text()
    # images with no pixels: OpenCV asserted on the colour ones in the subscription callback,
    # which ended the node
    from sensor_msgs.msg import Image
    for encoding, h in (("bgr8", 0), ("rgb8", 2), ("mono8", 0)):
        empty = Image(encoding=encoding, height=h, width=0, step=0)
        empty.header.stamp = peer.stamp(f.stamp + 1.0)
        peer.image_pub.publish(empty)
        peer.spin_for(0.2)
    peer.spin_for(1.0)
    assert proc.poll() is None and len(peer.odom) == 1, log.read_text()  # (their warning is
    # throttled behind the 32FC1 one: test_image_msg.py checks its text)
    peer.odom.clear()


def test_odometry_arrives_for_the_sample_bag(node_and_peer, sample_frames):
    proc, peer, log = node_and_peer
    frames = sample_frames[:N_FRAMES]
    publish(peer, frames)
    peer.wait_for(lambda: len(peer.odom) >= N_FRAMES, timeout=60.0)
    assert len(peer.odom) >= 0.9 * N_FRAMES, log.read_text()
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in peer.odom]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    image_stamps = {round(f.stamp, 6) for f in frames}
    assert all(round(s, 6) in image_stamps for s in stamps)
    assert {m.header.frame_id for m in peer.odom} == {"odom"}
    assert {m.child_frame_id for m in peer.odom} == {"base_link"}
    last = peer.odom[-1]
    assert np.hypot(last.pose.pose.position.x, last.pose.pose.position.z) > 1.0  # it moved
    cov = np.array(last.pose.covariance).reshape(6, 6)
    assert np.all(np.isfinite(cov)) and np.all(np.diag(cov) > 0)
    assert peer.paths and peer.paths[-1].header.frame_id == "odom" and len(peer.paths[-1].poses) >= 30


def test_a_burst_of_black_frames_is_survived(node_and_peer, sample_frames):
    proc, peer, log = node_and_peer
    before = len(peer.odom)
    t0 = sample_frames[N_FRAMES - 1].stamp
    black = [f._replace(image=np.zeros_like(f.image), stamp=t0 + 0.1 * (i + 1))
             for i, f in enumerate(sample_frames[:5])]
    publish(peer, black)
    publish(peer, [f._replace(stamp=t0 + 0.6 + 0.1 * i) for i, f in enumerate(sample_frames[N_FRAMES:N_FRAMES + 5])])
    peer.wait_for(lambda: len(peer.odom) >= before + 10, timeout=30.0)
    assert proc.poll() is None
    lost = peer.odom[before:before + 5]
    assert all(np.array(m.pose.covariance)[0] >= 1e5 for m in lost)
    assert "tracking lost" in log.read_text()
    assert len(peer.odom) >= before + 9


def test_reset_service_starts_a_new_trajectory(node_and_peer, sample_frames):
    from std_srvs.srv import Trigger

    proc, peer, log = node_and_peer
    client = peer.node.create_client(Trigger, "/vo_node/reset")
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(Trigger.Request())
    peer.wait_for(future.done, timeout=10.0)
    assert future.result().success
    before = len(peer.odom)
    t0 = sample_frames[-1].stamp + 10.0
    publish(peer, [f._replace(stamp=t0 + 0.1 * i) for i, f in enumerate(sample_frames[:3])])
    peer.wait_for(lambda: len(peer.odom) >= before + 3, timeout=30.0)
    first = peer.odom[before].pose.pose.position
    assert abs(first.x) + abs(first.y) + abs(first.z) < 1e-9


# -- time faults (issue 12): the published odometry must stay sane ------------------------------

MAX_STEP_RATIO = 3.0


@pytest.fixture(scope="module")
def truth():
    from pathlib import Path

    from epigraph_vo.data.bag import read_ground_truth

    _, poses = read_ground_truth(Path(__file__).resolve().parents[1] / "bags" / "sample_street")
    return poses[:, :3, 3]


def stamp_s(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def run_fault(peer, sample_frames, schedule, t0, expected):
    """Publish ``schedule`` ([(frame index, stamp offset from t0)]); the odometry that follows
    (waiting for ``expected`` messages)."""
    before = len(peer.odom)
    for i, offset in schedule:
        peer.publish_frame(sample_frames[i].image, sample_frames[i].K, t0 + offset)
        peer.spin_for(0.1)
    peer.wait_for(lambda: len(peer.odom) >= before + expected, timeout=60.0)
    peer.spin_for(1.0)  # anything more (a duplicate, a stale frame) would arrive by now
    return peer.odom[before:]


def assert_sane(messages, schedule, t0, truth):
    """Stamps strictly increase; no step beyond 3x the true motion between the two images."""
    index = {round(t0 + offset, 6): i for i, offset in schedule}
    stamps = [stamp_s(m) for m in messages]
    assert all(b > a for a, b in zip(stamps, stamps[1:])), stamps
    for a, b in zip(messages, messages[1:]):
        pa, pb = (np.array([m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z])
                  for m in (a, b))
        true = np.linalg.norm(truth[index[round(stamp_s(b), 6)]] - truth[index[round(stamp_s(a), 6)]])
        assert np.linalg.norm(pb - pa) <= MAX_STEP_RATIO * true + 1e-6, (stamp_s(b), np.linalg.norm(pb - pa), true)


def test_a_stamp_gap_is_not_extrapolated(node_and_peer, sample_frames, truth):
    proc, peer, log = node_and_peer
    t0 = sample_frames[0].stamp + 1000.0
    schedule = [(i, 0.1 * i) for i in range(10)] + [(i, 100.0 + 0.1 * i) for i in range(10, 16)]
    messages = run_fault(peer, sample_frames, schedule, t0, 16)
    assert len(messages) == 16, log.read_text()
    assert_sane(messages, schedule, t0, truth)
    assert np.array(messages[10].pose.covariance)[0] >= 1e5  # the break is flagged, not hidden
    assert "odometry.max_gap_s" in log.read_text()


def test_stale_stamps_are_dropped_and_never_published(node_and_peer, sample_frames, truth):
    proc, peer, log = node_and_peer
    t0 = sample_frames[0].stamp + 2000.0
    schedule = [(i, 0.1 * i) for i in range(10)] + [(10, 0.9 - 2.0), (2, 0.2)] + \
               [(i, 0.1 * i) for i in range(10, 15)]
    messages = run_fault(peer, sample_frames, schedule, t0, 15)
    assert [round(stamp_s(m) - t0, 3) for m in messages] == [round(0.1 * i, 3) for i in range(15)]
    assert_sane(messages, schedule, t0, truth)
    assert "stale frame dropped" in log.read_text()


def test_duplicate_stamps_are_dropped(node_and_peer, sample_frames, truth):
    proc, peer, log = node_and_peer
    t0 = sample_frames[0].stamp + 3000.0
    schedule = [(i, 0.1 * i) for i in range(10)] + [(9, 0.9), (10, 0.9)] + [(i, 0.1 * i) for i in range(10, 15)]
    messages = run_fault(peer, sample_frames, schedule, t0, 15)
    assert [round(stamp_s(m) - t0, 3) for m in messages] == [round(0.1 * i, 3) for i in range(15)]
    assert_sane(messages, [(i, 0.1 * i) for i in range(15)], t0, truth)
    assert "duplicate frame dropped" in log.read_text()


def test_no_odometry_message_is_older_than_the_one_before(node_and_peer):
    proc, peer, log = node_and_peer
    stamps = [stamp_s(m) for m in peer.odom]  # everything since the first test, faults included
    assert len(stamps) > 80 and all(b > a for a, b in zip(stamps, stamps[1:]))


def test_a_parameter_set_while_running_is_refused_with_the_reason(node_and_peer):
    """The config is read at start: `ros2 param set` would change nothing, so it is refused (as a
    read-only parameter is), and the node goes on; rclpy's own use_sim_time is not ours to refuse."""
    proc, peer, log = node_and_peer
    ok, reason = peer.set_parameter("graph.k", 8)
    assert not ok and reason.startswith("graph.k: read once, when the node is configured; restart vo_node")
    assert peer.set_parameter("use_sim_time", False) == (True, "")
    assert proc.poll() is None
