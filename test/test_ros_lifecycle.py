"""vo_lifecycle_node over real DDS, driven through lifecycle_msgs' ~/change_state and ~/get_state
as a lifecycle manager would, and fed by `epigraph-vo play --clock` with use_sim_time.

One node serves the module, through its states in order: unconfigured, configure, activate (a
bag played with /clock), deactivate, activate again, cleanup, shutdown (the process exits 0).
"""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ros_harness import node_session

SAMPLE_BAG = Path(__file__).resolve().parents[1] / "bags" / "sample_street"
BAG_START_S, BAG_END_S = 1_600_000_000.0, 1_600_000_009.9  # the sample bag's stamps


@pytest.fixture(scope="module")
def managed(tmp_path_factory):
    from diagnostic_msgs.msg import DiagnosticArray
    from lifecycle_msgs.srv import ChangeState, GetState

    log = tmp_path_factory.mktemp("lifecycle") / "vo_node.log"
    with node_session(log, ["solver.method:=magsac", "use_sim_time:=true"],
                      module="epigraph_vo.ros.lifecycle_node", name="vo_lifecycle_node") as (proc, peer, env):
        peer.diagnostics = peer.record(DiagnosticArray, "/diagnostics")
        peer.change = peer.node.create_client(ChangeState, "/vo_node/change_state")
        peer.get = peer.node.create_client(GetState, "/vo_node/get_state")
        assert peer.change.wait_for_service(timeout_sec=60.0), log.read_text()
        yield proc, peer, log, env


def call(peer, client, request, timeout=60.0):
    future = client.call_async(request)
    assert peer.wait_for(future.done, timeout), "no answer from the lifecycle service"
    return future.result()


def state(peer) -> str:
    from lifecycle_msgs.srv import GetState
    return call(peer, peer.get, GetState.Request()).current_state.label


def transition(peer, transition_id: int) -> bool:
    from lifecycle_msgs.srv import ChangeState
    request = ChangeState.Request()
    request.transition.id = transition_id
    return call(peer, peer.change, request).success


def subscribed(peer) -> bool:
    peer.spin_for(0.5)  # graph changes reach the peer by discovery
    return peer.node.count_subscribers("camera/image_raw") > 0


def test_unconfigured_it_holds_nothing(managed):
    proc, peer, log, _ = managed
    assert state(peer) == "unconfigured"
    assert not subscribed(peer) and peer.node.count_publishers("odom") == 0


def test_a_bad_value_is_refused_when_set_and_a_failing_configure_leaves_it_unconfigured(managed):
    from lifecycle_msgs.msg import Transition

    proc, peer, log, _ = managed
    ok, reason = peer.set_parameter("ros.processing_policy", "bogus")  # checked as it is set
    assert not ok and "ros.processing_policy" in reason and "every_frame" in reason
    # a value that fits the config but not the machine fails at configure, which reads it
    assert peer.set_parameter("solver.model", "/nonexistent/model.pt") == (True, "")
    assert peer.set_parameter("solver.method", "network")[0]
    assert not transition(peer, Transition.TRANSITION_CONFIGURE)
    assert state(peer) == "unconfigured" and "configure failed: /nonexistent/model.pt" in log.read_text()
    from epigraph_vo.config import SolverConfig
    assert peer.set_parameter("solver.model", SolverConfig().model)[0]
    assert peer.set_parameter("solver.method", "magsac")[0]


def test_configure_builds_the_core_but_does_not_subscribe(managed):
    from lifecycle_msgs.msg import Transition

    proc, peer, log, _ = managed
    assert transition(peer, Transition.TRANSITION_CONFIGURE)
    assert state(peer) == "inactive"
    assert peer.node.count_publishers("odom") == 1 and not subscribed(peer)
    assert "configured: matcher=sift solver=magsac" in log.read_text()
    # configured, the config is read: a change would do nothing, so it is refused with the reason
    ok, reason = peer.set_parameter("graph.k", 8)
    assert not ok and "graph.k: read once, when the node is configured" in reason


def test_activate_tracks_a_bag_played_with_clock_on_sim_time(managed):
    from lifecycle_msgs.msg import Transition

    proc, peer, log, env = managed
    assert transition(peer, Transition.TRANSITION_ACTIVATE)
    assert state(peer) == "active" and subscribed(peer)
    play = subprocess.run([sys.executable, "-m", "epigraph_vo.cli", "play", str(SAMPLE_BAG), "--rate", "2",
                           "--clock", "--topics", "camera/image_raw", "camera/camera_info",
                           "--wait-for-subscribers", "20"], env=env, capture_output=True, text=True, timeout=120)
    assert play.returncode == 0, play.stdout + play.stderr
    peer.spin_for(2.0)
    assert len(peer.odom) >= 10, log.read_text()
    # the node's clock is the bag's: diagnostics are stamped in 2020, latency is stamp to sim now
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in peer.diagnostics]
    assert stamps and all(BAG_START_S <= s <= BAG_END_S + 1.0 for s in stamps), stamps
    values = [{kv.key: kv.value for kv in m.status[0].values} for m in peer.diagnostics]
    latencies = [float(v["latency stamp to publish (ms)"]) for v in values if v["frames processed"] != "0"]
    assert latencies and max(latencies) < 1000.0  # within a second of bag time, not 5 years


def test_deactivate_stops_processing_and_keeps_the_trajectory(managed):
    from lifecycle_msgs.msg import Transition

    proc, peer, log, _ = managed
    assert transition(peer, Transition.TRANSITION_DEACTIVATE)
    assert state(peer) == "inactive" and not subscribed(peer)
    last = peer.odom[-1]
    frame_stamp = BAG_END_S + 0.1
    from epigraph_vo.data.bag import BagSequence
    frames = [f for _, f in zip(range(2), BagSequence(SAMPLE_BAG))]
    n = len(peer.odom)
    peer.publish_frame(frames[0].image, frames[0].K, frame_stamp)
    peer.spin_for(1.0)
    assert len(peer.odom) == n  # nobody listens while inactive
    assert transition(peer, Transition.TRANSITION_ACTIVATE) and subscribed(peer)
    peer.wait_for_node(10.0)
    peer.publish_frame(frames[1].image, frames[1].K, frame_stamp + 0.1)
    assert peer.wait_for(lambda: len(peer.odom) > n, timeout=30.0), log.read_text()
    p, q = peer.odom[-1].pose.pose.position, last.pose.pose.position
    assert np.hypot(p.x, p.z) > 5.0 and np.hypot(p.x - q.x, p.z - q.z) < 3.0  # where it was, not the origin
    assert transition(peer, Transition.TRANSITION_DEACTIVATE)


def test_cleanup_frees_the_core_and_shutdown_exits(managed):
    from lifecycle_msgs.msg import Transition

    proc, peer, log, _ = managed
    assert transition(peer, Transition.TRANSITION_CLEANUP)
    assert state(peer) == "unconfigured"
    peer.spin_for(0.5)
    assert peer.node.count_publishers("odom") == 0
    assert peer.set_parameter("graph.k", 8) == (True, "")  # unconfigured again: the next configure reads it
    assert transition(peer, Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
    assert proc.wait(timeout=20.0) == 0, log.read_text()
