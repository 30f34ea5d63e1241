"""The work of `vo_node`, in the steps of a managed node's life, so the plain node and the
lifecycle node share it:

- ``configure``: read the parameters into the config, build the core (matcher, solver, model,
  BA), create the publishers and ``~/reset`` (the first frame is then not slow);
- ``activate``: start the frame worker, the subscriptions and the 1 Hz ``/diagnostics``;
- ``deactivate``: stop all three; the core keeps its state (the trajectory goes on when the
  front end is activated again);
- ``cleanup``: free the core and the publishers.

Frames are handed to a worker thread so the subscription callback never blocks the executor:
``ros.processing_policy: latest`` keeps only the newest unprocessed image (a live camera: stale
frames are dropped under load); ``every_frame`` queues images in order, at most
``ros.queue_frames`` (then the oldest is dropped, with a throttled warning).

An image is decoded in its callback (:mod:`epigraph_vo.data.image_msg`: every encoding, or the
compressed transport) and, where its CameraInfo gives a lens distortion, undistorted off the
callback (:mod:`epigraph_vo.data.undistortion`, ``ros.undistort``): on the worker, or with
``odometry.overlap`` on the core's prefetch thread, which describes the image next in line while
the worker solves the one before it (as ``replay`` does). A callback that meets what it did not
foresee logs it and the node goes on (``_guarded``).

Only what is about messages and queues lives here. What is about time itself (stale and
duplicate stamps, gaps, a looped bag's jump back) is decided by the core, as in ``replay``; where
the core starts a new trajectory, the outputs start again with it.
"""
from __future__ import annotations

import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from std_srvs.srv import Trigger

from epigraph_vo.data.image_msg import ImageMessageError, decode_compressed, decode_image
from epigraph_vo.data.odometry_msg import extrinsic_to_T
from epigraph_vo.data.undistortion import (ReceivedFrame, Undistortion, UndistortionError, camera_model,
                                           is_distorted, rectification)
from epigraph_vo.ros import diagnostics
from epigraph_vo.ros.conversions import camera_info_to_K, stamp_to_sec
from epigraph_vo.ros.lookahead import Lookahead
from epigraph_vo.ros.outputs import Outputs
from epigraph_vo.ros.parameters import guard_config, image_qos, read_config, reliable_qos
from epigraph_vo.throttle import PERIOD_S
from epigraph_vo.worker import Worker

DIAGNOSTICS_PERIOD_S = 1.0  # /diagnostics at 1 Hz, as diagnostic_updater publishes


class Frontend:
    """The front end of one node (a ``rclpy.node.Node`` or a ``LifecycleNode``)."""

    def __init__(self, node):
        self.node = node
        self.cfg = None
        self.vo = self.mapper = self.outputs = None
        self._K: np.ndarray | None = None  # the intrinsics of the images the core gets (rectified)
        self._camera = None  # the CameraInfo fields _K was taken from (a change rebuilds _K and the next)
        self._undistortion: Undistortion | None = None  # None: the images are used as they arrive
        self._waiting_image: Image | None = None  # the newest image received before any K
        self._lock = threading.Lock()  # guards the core between the worker and ~/reset
        self._worker: Worker | None = None
        self._prefetching = threading.Lock()  # the callback and the worker both hand the next image on
        self._prefetched: ReceivedFrame | None = None  # the last image handed to the core's prefetch
        self._lookahead = Lookahead()  # under `latest`: whether a queued image is worth describing ahead
        self._subscriptions: list = []
        self._services: list = []
        self._timer = None
        self.stats = diagnostics.FrontendStats()
        self._last_report = self.stats.snapshot()
        guard_config(node, lambda: self.cfg is not None)

    @property
    def log(self):
        return self.node.get_logger()

    # -- the lifecycle -------------------------------------------------------------------------

    def configure(self) -> None:
        """Config and core; raises ConfigError (or another EpigraphError) for a bad parameter."""
        from epigraph_vo.odometry import VisualOdometry
        from epigraph_vo.odometry.local_mapping import LocalMapper

        self.cfg = cfg = read_config(self.node)
        T_base_cam = extrinsic_to_T(cfg.ros.base_to_camera)
        # BA runs on its own thread, off the hot path; refinements reach the chain on later frames
        self.mapper = LocalMapper(cfg.ba, asynchronous=True) if cfg.ba.enabled else None
        self.vo = VisualOdometry(cfg, mapper=self.mapper)
        self.vo.warm_up()  # so the first image is as fast as the others
        self.outputs = Outputs(self.node, cfg, T_base_cam)
        self._diagnostics_pub = self.node.create_publisher(DiagnosticArray, "/diagnostics", reliable_qos())
        self._services = [self.node.create_service(Trigger, "~/reset", self._on_reset)]
        self.log.info(f"configured: matcher={cfg.matcher.name} solver={cfg.solver.method} "
                      f"policy={cfg.ros.processing_policy} image={cfg.ros.image_topic} -> {cfg.ros.odom_topic}")

    def activate(self) -> None:
        ros = self.cfg.ros
        depth = 1 if ros.processing_policy == "latest" else ros.queue_frames
        self._worker = Worker("vo_worker", self._process, maxlen=depth)
        self.stats = diagnostics.FrontendStats()
        self._last_report = self.stats.snapshot()
        qos = image_qos(ros)
        self._subscriptions = [
            self._image_subscription(ros, qos),
            self.node.create_subscription(CameraInfo, ros.camera_info_topic,
                                          self._guarded(self._on_camera_info), qos),
        ]
        if ros.speed_topic:  # wheel odometry or GNSS: the `external` scale policy's speed
            self._subscriptions.append(self.node.create_subscription(Odometry, ros.speed_topic,
                                                                     self._guarded(self._on_speed), 10))
        self._timer = self.node.create_timer(DIAGNOSTICS_PERIOD_S, self._guarded(self._publish_diagnostics))

    def _image_subscription(self, ros, qos):
        if ros.image_transport == "compressed":
            # image_transport's name for the compressed twin: the base topic as remapped (launch's
            # `image:=/cam/image_raw`), then /compressed, so one remapping serves both transports
            base = self.node.resolve_topic_name(ros.image_topic)
            return self.node.create_subscription(CompressedImage, base + "/compressed",
                                                 self._guarded(self._on_image), qos)
        return self.node.create_subscription(Image, ros.image_topic, self._guarded(self._on_image), qos)

    def deactivate(self) -> None:
        """Stop taking and processing images; the core and the trajectory stay as they are."""
        for sub in self._subscriptions:
            self.node.destroy_subscription(sub)
        self._subscriptions = []
        if self._timer is not None:
            self.node.destroy_timer(self._timer)
            self._timer = None
        if self._worker is not None:
            self._worker.close(timeout=10.0)  # returns once the frame in hand is published
            self._worker = None

    def cleanup(self) -> None:
        """Free the core (the model), the publishers and the service."""
        self.deactivate()
        if self.vo is not None:
            self.vo.close()  # the prefetch thread (odometry.overlap)
        if self.mapper is not None:
            self.mapper.close()
        if self.outputs is not None:
            self.outputs.destroy()
            self.node.destroy_publisher(self._diagnostics_pub)
        for service in self._services:
            self.node.destroy_service(service)
        self._services = []
        self.vo = self.mapper = self.outputs = self.cfg = None
        self._K = self._waiting_image = self._camera = self._undistortion = None

    # -- callbacks -----------------------------------------------------------------------------

    def _on_camera_info(self, msg: CameraInfo) -> None:
        K = camera_info_to_K(msg)
        if K is None:
            self.log.warning("camera_info has no valid K; ignored", throttle_duration_sec=PERIOD_S)
            return
        first = self._K is None
        camera = camera_model(msg)
        if camera != self._camera:
            self._camera = camera
            self._K, self._undistortion = self._rectification(camera, K)
        self.stats.set(waiting_for_camera_info=False)
        if first and self._waiting_image is not None:
            # drivers publish an image and its CameraInfo with one stamp, in either order
            self._take(self._waiting_image)
        self._waiting_image = None

    def _rectification(self, camera, K: np.ndarray):
        """The images' intrinsics and their undistortion (None: none needed, or none possible)."""
        try:
            K, undistortion = rectification(camera, K, self.cfg.ros.undistort)
        except UndistortionError as exc:
            self.log.warning(f"images used as they arrive, distorted: {exc}")
            return K, None
        if undistortion is not None:
            self.log.info(f"undistorting {camera.width}x{camera.height} images ({camera.model}, "
                          f"d={list(camera.D)}) before matching; their intrinsics are camera_info's P")
        elif is_distorted(camera):
            self.log.info(f"camera_info has {camera.model} distortion; ros.undistort is false, so the "
                          "images are taken as rectified")
        return K, undistortion

    def _on_image(self, msg: Image) -> None:
        self.stats.count(received=1)
        self._take(msg)

    def _take(self, msg: Image) -> None:
        """Decode and queue an image (or hold it back until the first K)."""
        if self._K is None:
            self.log.warning(f"waiting for {self.cfg.ros.camera_info_topic}: image held back",
                             throttle_duration_sec=PERIOD_S)
            self.stats.set(waiting_for_camera_info=True)
            self._waiting_image = msg
            return
        try:
            gray = decode_compressed(msg) if isinstance(msg, CompressedImage) else decode_image(msg)
        except ImageMessageError as exc:
            self._skipped(str(exc))
            return
        size, expected = (gray.shape[1], gray.shape[0]), self._camera.size
        if expected is not None and size != expected:
            if self._undistortion is not None:
                self._skipped(f"it is {size[0]}x{size[1]}, camera_info is for {expected[0]}x{expected[1]}")
                return
            self.log.warning(f"images are {size[0]}x{size[1]} but camera_info is for {expected[0]}x"
                             f"{expected[1]}: its K is used as it is", throttle_duration_sec=PERIOD_S)
        frame = ReceivedFrame(stamp_to_sec(msg.header.stamp), gray, self._K.copy(), self._undistortion)
        worker = self._worker
        if worker is None:
            return
        if not worker.put((frame, msg)):
            self._dropped_from_queue()
        self._prefetch_next(arrived=time.monotonic())  # where it is next in line (the worker busy)

    def _skipped(self, why: str) -> None:
        """An image that cannot be used: a throttled warning, and /diagnostics counts it and says why."""
        self.stats.count(skipped=1)
        self.stats.set(last_skipped=why)
        self.log.warning(f"image skipped: {why}", throttle_duration_sec=PERIOD_S)

    def _dropped_from_queue(self) -> None:
        self.stats.count(dropped_queue=1)
        if self.cfg.ros.processing_policy == "every_frame":  # under `latest` dropping is the policy
            self.log.warning(f"every_frame: {self.cfg.ros.queue_frames} images already wait "
                             "(ros.queue_frames): the oldest was dropped; processing is slower than the input",
                             throttle_duration_sec=PERIOD_S)

    def _on_speed(self, msg: Odometry) -> None:
        v = msg.twist.twist.linear
        speed = float(np.sqrt(v.x * v.x + v.y * v.y + v.z * v.z))
        if np.isfinite(speed):
            self.vo.scale.set_external_speed(speed)

    def _on_reset(self, request, response):
        try:
            with self._lock:
                self.vo.reset()
                self.outputs.reset()
            if self._worker is not None:
                self._worker.clear()
        except Exception as exc:  # noqa: BLE001 - the caller gets the failure, the node goes on
            response.success, response.message = False, f"reset failed: {type(exc).__name__}: {exc}"
            self.log.error(response.message)
            return response
        response.success = True
        response.message = "odometry reset: the next image starts a new trajectory at the origin"
        self.log.info(response.message)
        return response

    def _guarded(self, callback):
        """``callback`` for the executor, with an unexpected exception logged (throttled) instead
        of raised: rclpy re-raises a callback's exception out of ``spin``, which ends the node, and
        a robot's odometry must outlive one message it did not foresee (as the frame worker does).
        Once a stop request has shut the context down, the exception ends the spin (``run``)."""
        def guarded(*args):
            try:
                return callback(*args)
            except Exception as exc:  # noqa: BLE001
                if not self.node.context.ok():
                    raise
                self.log.error(f"{callback.__name__} failed, the node goes on: {type(exc).__name__}: {exc}",
                               throttle_duration_sec=PERIOD_S)
                return None
        return guarded

    # -- worker --------------------------------------------------------------------------------

    def _prefetch_next(self, arrived: float | None = None) -> None:
        """``odometry.overlap``: hand the image next in line to the core's prefetch, once; it is
        undistorted and described on the core's second thread while the worker solves the one
        before it. Called as an image is queued (``arrived``: when; under ``latest`` it is handed
        on only where a newer one is not expected first, :mod:`epigraph_vo.ros.lookahead`) and
        as the worker takes one."""
        worker = self._worker
        if not self.cfg.odometry.overlap or worker is None:
            return
        if arrived is not None:
            self._lookahead.arrived(arrived)
            if self.cfg.ros.processing_policy == "latest" and not self._lookahead.worth_describing(arrived):
                return
        with self._prefetching:
            item = worker.peek()
            if item is None or item[0] is self._prefetched:
                return
            self._prefetched = item[0]
            self.vo.prefetch(item[0])

    def _process(self, items) -> None:
        """On the worker thread: the odometry core, then publishing."""
        for frame, msg in items:
            self._lookahead.started(time.monotonic())
            try:
                self._prefetch_next()
                _ = frame.image  # undistorted here, off the callback (`latest` drops most images), unless prefetched
                self._process_one(frame, msg)
            except Exception as exc:  # noqa: BLE001 - the node must outlive any single frame
                if not self.node.context.ok():  # a stop request invalidated the publishers
                    return
                self.log.error(f"frame dropped: {type(exc).__name__}: {exc}", throttle_duration_sec=PERIOD_S)
            finally:
                self._lookahead.finished(time.monotonic())

    def _process_one(self, frame: ReceivedFrame, msg: Image | CompressedImage) -> None:
        with self._lock:
            est = self.vo.process(frame)
            if est is None:  # not after the last stamp: the core dropped it and said why
                self.stats.count(dropped_stamp=1)
                return
            if est.restarted:  # another stream (a looped bag): the path and the twist start again
                self.outputs.reset()
                self.stats.count(restarts=1)
            if est.is_keyframe and isinstance(msg, CompressedImage):  # keyframe/image is an Image:
                msg = grey_image_msg(frame.received, msg.header)  # made for keyframes only, not every frame
            self.outputs.publish(est, msg)
        if est.lost:
            self.log.warning(f"tracking lost: {est.message}", throttle_duration_sec=PERIOD_S)
        now = self.node.get_clock().now().nanoseconds * 1e-9
        self.stats.processed(est, 1e3 * (now - est.stamp), self._ba_window_ms())

    def _ba_window_ms(self) -> float:
        windows = self.mapper.profile.window_ms if self.mapper is not None else []
        return windows[-1] if windows else float("nan")

    # -- diagnostics ---------------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        now, before = self.stats.snapshot(), self._last_report
        self._last_report = now
        ros = self.cfg.ros
        level, message = diagnostics.health(now, before, ros.diagnostics_lost_frames, ros.diagnostics_idle_s,
                                            queue_drops_warn=ros.processing_policy == "every_frame")
        values = diagnostics.key_values(now, before, self.cfg.solver.method, self.cfg.ba.enabled,
                                        self.cfg.odometry.overlap)
        self._diagnostics_pub.publish(diagnostics.diagnostic_array(
            self.node.get_clock().now().to_msg(), f"{self.node.get_name()}: visual odometry",
            ros.image_topic, level, message, values))


def grey_image_msg(gray: np.ndarray, header) -> Image:
    """A mono8 sensor_msgs/Image of ``gray`` under ``header`` (a compressed image, as decoded)."""
    msg = Image(header=header, height=gray.shape[0], width=gray.shape[1], encoding="mono8",
                step=gray.shape[1])
    msg.data = np.ascontiguousarray(gray).tobytes()
    return msg
