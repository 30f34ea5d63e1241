"""Publish a rosbag2 bag's messages with rclpy, as `ros2 bag play` does (which the PyPI wheels lack).

Messages go out as the CDR bytes stored in the bag (``Publisher.publish(bytes)``), so nothing is
re-encoded. Timing follows the bag's receive stamps divided by ``rate``; with ``clock`` the bag
time is also published on ``/clock`` (rosgraph_msgs/Clock) so nodes with ``use_sim_time`` follow.
"""
from __future__ import annotations

import importlib
import time
from pathlib import Path

import rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

CLOCK_PERIOD_S = 0.01  # /clock at 100 Hz between messages, as ros2 bag play --clock does


def message_class(msgtype: str):
    """``'sensor_msgs/msg/Image'`` -> the rclpy message class."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


class BagPlayer(Node):
    """Publishes every connection of a bag on its own topic (optionally only ``topics``)."""

    def __init__(self, bag: str | Path, rate: float = 1.0, clock: bool = False,
                 topics: list[str] | None = None, wait_for_subscribers: float = 0.0):
        super().__init__("epigraph_vo_player")
        from rosbags.highlevel import AnyReader

        self.bag = Path(bag)
        self.rate = float(rate)
        self.reader = AnyReader([self.bag])
        self.reader.open()
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        self.connections = [c for c in self.reader.connections if topics is None or c.topic in topics]
        self.publishers_by_topic = {c.topic: self.create_publisher(message_class(c.msgtype), c.topic, qos)
                                    for c in self.connections}
        self.clock_pub = None
        if clock:
            from rosgraph_msgs.msg import Clock
            self.clock_pub = self.create_publisher(Clock, "/clock", qos)
        self.wait_for_subscribers = float(wait_for_subscribers)

    def _wait_for_subscribers(self) -> None:
        """Up to ``wait_for_subscribers`` s until every topic has a subscriber; then it plays
        anyway, and names the topics nobody subscribed to (a bag's ground truth often has none)."""
        if self.wait_for_subscribers <= 0:
            return
        deadline = time.monotonic() + self.wait_for_subscribers
        while True:
            unread = [t for t, p in self.publishers_by_topic.items() if p.get_subscription_count() == 0]
            if not unread:
                return
            if time.monotonic() >= deadline:
                break
            time.sleep(0.05)
        self.get_logger().warning(f"no subscriber on {', '.join(sorted(unread))} after "
                                  f"{self.wait_for_subscribers:g} s: playing anyway (--topics plays only the ones named)")

    def _publish_clock(self, stamp_ns: int) -> None:
        from rosgraph_msgs.msg import Clock
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(stamp_ns), 1_000_000_000)
        self.clock_pub.publish(msg)

    def play(self, progress: bool = True) -> int:
        """Publish everything in time order; returns the number of messages published."""
        from tqdm import tqdm

        self._wait_for_subscribers()
        total = sum(c.msgcount for c in self.connections)
        start_wall, start_bag, n = None, None, 0
        with tqdm(total=total, desc=f"play {self.bag.name}", unit="msg", disable=not progress) as bar:
            for conn, stamp_ns, raw in self.reader.messages(connections=self.connections):
                if start_wall is None:
                    start_wall, start_bag = time.monotonic(), stamp_ns
                due = start_wall + (stamp_ns - start_bag) * 1e-9 / self.rate
                self._sleep_until(due, stamp_ns)
                self.publishers_by_topic[conn.topic].publish(bytes(raw))
                n += 1
                bar.update(1)
        return n

    def _sleep_until(self, due: float, stamp_ns: int) -> None:
        while True:
            now = time.monotonic()
            if self.clock_pub is not None:
                self._publish_clock(stamp_ns - int(max(due - now, 0.0) * 1e9 * self.rate))
            if now >= due:
                return
            time.sleep(min(due - now, CLOCK_PERIOD_S))

    def destroy_node(self) -> None:
        self.reader.close()
        super().destroy_node()


def play_bag(bag: str | Path, rate: float = 1.0, clock: bool = False, topics=None,
             wait_for_subscribers: float = 0.0, progress: bool = True) -> int:
    """Initialize rclpy, play the bag once, shut down. Returns the number of messages published."""
    rclpy.init()
    player = None
    try:
        player = BagPlayer(bag, rate=rate, clock=clock, topics=topics,
                           wait_for_subscribers=wait_for_subscribers)
        return player.play(progress=progress)
    finally:
        if player is not None:
            player.destroy_node()
        rclpy.try_shutdown()
