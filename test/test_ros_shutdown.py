"""A stop request is a clean exit whenever it lands (``epigraph_vo.ros.run``).

SIGINT (Ctrl-C, ``ros2 launch``'s first signal) and SIGTERM (launch's second, ``docker stop``,
systemd) end the process with code 0 and no traceback: during start-up, while frames are
processed, and while callbacks publish. rclpy shuts the context down on its own thread, so the
main thread meets the stop as an ``RCLError`` from whatever rclpy call it is in; before the fix
a SIGTERM exited 1 with a traceback in about a third of these runs, and one such SIGINT failed
CI (stop 29).
"""
import random
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from ros_harness import node_session

# a node whose 1 kHz timer publishes in bursts: a stop lands in a publish, or in the executor's
# next wait set, nearly every time
BUSY_NODE = textwrap.dedent("""
    import sys

    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import String

    from epigraph_vo.ros.run import run


    class Busy(Node):
        def __init__(self):
            super().__init__("busy_publisher")
            self.pub = self.create_publisher(String, "chatter", 10)
            self.create_timer(0.001, self.tick)
            self.ticks = 0

        def tick(self):
            for _ in range(20):
                self.pub.publish(String(data="x" * 100))
            self.ticks += 1
            if self.ticks == 50:
                print("publishing", flush=True)

        def close(self):
            pass


    sys.exit(run(Busy, rclpy.spin, "busy_publisher"))
""")


def stop_busy_node(sig: int, after_s: float) -> tuple[int, str]:
    """The exit code and output of the busy node sent ``sig`` ``after_s`` into its publishing."""
    from epigraph_vo.ros.launch import ros_env

    env = ros_env(random.randint(1, 200))
    proc = subprocess.Popen([sys.executable, "-c", BUSY_NODE], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        line = proc.stdout.readline()  # "publishing": rclpy is up and the timer is running
        assert line.strip() == "publishing", line + proc.stdout.read()
        time.sleep(after_s)
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, out


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
@pytest.mark.parametrize("after_s", [0.0, 0.05, 0.2, 0.5])
def test_a_stop_under_publishing_callbacks_exits_0_without_a_traceback(sig, after_s):
    code, out = stop_busy_node(sig, after_s)
    assert code == 0 and "Traceback" not in out, f"exit {code}:\n{out}"


def test_sigterm_during_start_up_and_while_processing_exits_0(tmp_path):
    """vo_node met with SIGTERM as soon as it is on the graph (it is still building its core), and
    a second one while it processes frames."""
    from pathlib import Path

    from epigraph_vo.data.bag import BagSequence

    params = ["ros.processing_policy:=every_frame", "solver.method:=magsac"]
    log = tmp_path / "start_up.log"
    with node_session(log, params) as (proc, peer, _):
        assert peer.wait_for(lambda: "vo_node" in peer.node.get_node_names(), 60.0), log.read_text()
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
    assert "Traceback" not in log.read_text(), log.read_text()

    frames = [f for _, f in zip(range(30), BagSequence(Path(__file__).resolve().parents[1] / "bags" / "sample_street"))]
    log = tmp_path / "processing.log"
    with node_session(log, params) as (proc, peer, _):
        assert peer.wait_for_node(60.0), log.read_text()
        for f in frames:
            peer.publish_frame(f.image, f.K, f.stamp)
            peer.spin_for(0.05)
            if len(peer.odom) >= 3:
                break
        assert len(peer.odom) >= 3, log.read_text()
        proc.send_signal(signal.SIGTERM)  # frames still queued and in hand
        proc.wait(timeout=30)
    text = log.read_text()
    assert "Traceback" not in text and "frame dropped" not in text, text
