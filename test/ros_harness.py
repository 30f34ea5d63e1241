"""A real rclpy peer for the node tests: publishes images and camera info to `vo_node` and records
what it publishes."""
from __future__ import annotations

import contextlib
import os
import random
import time

import numpy as np


class Peer:
    """The test's side of the middleware (call inside a process where rclpy is initialized)."""

    def __init__(self, image_qos=None):
        """image_qos: the image publisher's QoS (default: sensor data, as a camera driver's)."""
        import rclpy
        from nav_msgs.msg import Odometry, Path as PathMsg
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import CameraInfo, Image

        self.rclpy = rclpy
        self.node = rclpy.create_node("epigraph_vo_test_peer")
        self.image_pub = self.node.create_publisher(Image, "camera/image_raw", image_qos or qos_profile_sensor_data)
        self.info_pub = self.node.create_publisher(CameraInfo, "camera/camera_info", 10)
        self.odom: list = []
        self.paths: list = []
        self.node.create_subscription(Odometry, "odom", self.odom.append, 100)
        self.node.create_subscription(PathMsg, "path", self.paths.append, 10)

    def record(self, msg_type, topic: str, depth: int = 100) -> list:
        """A list that fills with the messages arriving on ``topic`` (reliable, keep last ``depth``)."""
        received: list = []
        self.node.create_subscription(msg_type, topic, received.append, depth)
        return received

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.02)

    def wait_for(self, predicate, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
        return predicate()

    def wait_for_node(self, timeout: float = 30.0) -> bool:
        """Until the node's endpoints are matched, plus a second for discovery to settle on its side
        (a best-effort sample sent the instant matching completes can still be lost)."""
        up = self.wait_for(lambda: self.image_pub.get_subscription_count() > 0
                           and self.info_pub.get_subscription_count() > 0
                           and self.node.count_publishers("odom") > 0, timeout)
        self.spin_for(1.0)
        return up

    def camera_info(self, K: np.ndarray, width: int, height: int, stamp):
        from sensor_msgs.msg import CameraInfo
        msg = CameraInfo()
        msg.header.stamp = stamp
        msg.header.frame_id = "camera_optical"
        msg.width, msg.height = width, height
        msg.k = [float(v) for v in np.asarray(K).reshape(-1)]
        return msg

    @staticmethod
    def image(gray: np.ndarray, stamp, encoding: str = "mono8"):
        from sensor_msgs.msg import Image
        msg = Image()
        msg.header.stamp = stamp
        msg.header.frame_id = "camera_optical"
        msg.height, msg.width = gray.shape[:2]
        if encoding in ("bgr8", "rgb8"):
            data = np.repeat(gray[:, :, None], 3, axis=2)
            msg.step = msg.width * 3
        elif encoding == "32FC1":  # a depth image's encoding, which the node does not read
            data = gray.astype(np.float32) / 255.0
            msg.step = msg.width * 4
        else:
            data = gray
            msg.step = msg.width
        msg.encoding = encoding
        msg.data = np.ascontiguousarray(data).tobytes()
        return msg

    @staticmethod
    def stamp(seconds: float):
        """Seconds -> builtin_interfaces/Time, rounded to the ns as the bag writer rounds them."""
        from builtin_interfaces.msg import Time
        sec, nanosec = divmod(int(round(seconds * 1e9)), 1_000_000_000)
        return Time(sec=sec, nanosec=nanosec)

    def publish_frame(self, gray, K, seconds, encoding="mono8", with_info=True) -> None:
        stamp = self.stamp(seconds)
        if with_info:
            self.info_pub.publish(self.camera_info(K, gray.shape[1], gray.shape[0], stamp))
        self.image_pub.publish(self.image(gray, stamp, encoding))

    def set_parameter(self, name: str, value, node: str = "/vo_node", timeout: float = 30.0) -> tuple[bool, str]:
        """`ros2 param set`'s service call: whether ``node`` took the value, and its reason if not."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client = self.node.create_client(SetParameters, f"{node}/set_parameters")
        try:
            assert client.wait_for_service(timeout_sec=10.0), f"no {node}/set_parameters"
            future = client.call_async(SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]))
            assert self.wait_for(future.done, timeout), f"no answer from {node}/set_parameters"
            result = future.result().results[0]
            return result.successful, result.reason
        finally:
            self.node.destroy_client(client)

    def destroy(self) -> None:
        self.node.destroy_node()


@contextlib.contextmanager
def node_session(log, params, module="epigraph_vo.ros.vo_node", image_qos=None, name="vo_node", remaps=()):
    """A node process in a fresh DDS domain and this process's peer on it: ``(proc, peer, env)``.

    On exit the peer is destroyed, rclpy shut down and the node stopped, which must exit 0.
    """
    import rclpy

    from epigraph_vo.ros.launch import ros_env, start_vo_node, stop

    domain = random.randint(1, 200)
    env = ros_env(domain)
    os.environ.update(env)
    proc = start_vo_node(domain, log, params, module=module, remaps=remaps)
    rclpy.init()
    peer = Peer(image_qos)
    try:
        yield proc, peer, env
    finally:
        peer.destroy()
        rclpy.try_shutdown()
        code = stop(proc)
    assert code == 0, f"{name} exited with {code}:\n{log.read_text()}"
