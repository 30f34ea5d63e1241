"""Lens distortion removed from the image before matching, as ``image_proc``'s rectify does.

The pose solvers and the network read pinhole coordinates ``K^-1 x``: a camera's ``image_raw``
with barrel distortion bends every epipolar line. ``sensor_msgs/CameraInfo`` carries the model
(``distortion_model``, ``d``), the rectification ``r`` and the rectified intrinsics ``p``; one
:class:`Undistortion` is built from those fields (of an rclpy or a rosbags message: both have
them) and remaps every image of that camera. The rectified image's intrinsics are ``P[:3, :3]``
(``K`` where ``P`` is unset), as for any consumer of ``image_rect``.
"""
from __future__ import annotations

import threading
from typing import NamedTuple

import numpy as np

# sensor_msgs/distortion_models.hpp: the models OpenCV's undistortion implements
PLUMB_BOB, RATIONAL_POLYNOMIAL, EQUIDISTANT = "plumb_bob", "rational_polynomial", "equidistant"
MODELS = (PLUMB_BOB, RATIONAL_POLYNOMIAL, EQUIDISTANT)


class UndistortionError(ValueError):
    """A CameraInfo whose distortion this package cannot remove (an unknown model)."""


class CameraModel(NamedTuple):
    """The CameraInfo fields that decide the undistortion (hashable: a new one rebuilds the maps)."""

    K: tuple
    D: tuple
    model: str
    R: tuple
    P: tuple
    width: int
    height: int

    @property
    def size(self) -> tuple[int, int] | None:
        """``(width, height)`` of the images it describes; None where the CameraInfo leaves it 0."""
        return (self.width, self.height) if self.width > 0 and self.height > 0 else None


def camera_model(msg) -> CameraModel:
    """The undistortion's fields of a CameraInfo message (rclpy or rosbags)."""
    return CameraModel(tuple(float(v) for v in msg.k), tuple(float(v) for v in msg.d),
                       str(msg.distortion_model), tuple(float(v) for v in msg.r),
                       tuple(float(v) for v in msg.p), int(msg.width), int(msg.height))


def is_distorted(cam: CameraModel) -> bool:
    return any(v != 0.0 for v in cam.D)


def rectification(cam: CameraModel, K: np.ndarray, enabled: bool = True):
    """``(K, undistortion)`` for the images of ``cam`` (CameraInfo's valid ``K``): its intrinsics
    and :class:`Undistortion`, or ``(K, None)`` where there is no distortion or ``enabled``
    (``ros.undistort``) is off. Raises :class:`UndistortionError` for one it cannot remove."""
    if not (enabled and is_distorted(cam)):
        return K, None
    undistortion = Undistortion(cam)
    return undistortion.K, undistortion


class Undistortion:
    """Remaps ``width x height`` grey images of one camera to its rectified pinhole image."""

    def __init__(self, cam: CameraModel):
        import cv2

        if cam.model not in MODELS:
            raise UndistortionError(f"distortion model {cam.model!r} is not supported "
                                    f"(use {', '.join(MODELS)}, or rectified images)")
        if cam.size is None:
            raise UndistortionError(f"camera_info has no image size ({cam.width}x{cam.height})")
        K = np.asarray(cam.K, float).reshape(3, 3)
        R = np.asarray(cam.R, float).reshape(3, 3) if len(cam.R) == 9 else np.zeros((3, 3))
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6):  # unset (zeros): no rectifying rotation
            R = np.eye(3)
        P = np.asarray(cam.P, float).reshape(3, 4)[:, :3] if len(cam.P) == 12 else np.zeros((3, 3))
        self.K = P.copy() if P[0, 0] > 0 and P[1, 1] > 0 else K.copy()
        self.size = cam.size
        D = np.asarray(cam.D, float)
        if cam.model == EQUIDISTANT:
            self._maps = cv2.fisheye.initUndistortRectifyMap(K, D[:4], R, self.K, self.size, cv2.CV_16SC2)
        else:
            self._maps = cv2.initUndistortRectifyMap(K, D, R, self.K, self.size, cv2.CV_16SC2)

    def __call__(self, image: np.ndarray) -> np.ndarray:
        """The rectified image (``uint8 [H, W]``, the size the camera_info names)."""
        import cv2

        h, w = image.shape[:2]
        if (w, h) != self.size:
            raise UndistortionError(f"a {w}x{h} image, but camera_info is for {self.size[0]}x{self.size[1]}")
        return cv2.remap(image, *self._maps, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)


def through_lens(image: np.ndarray, K: np.ndarray, D) -> np.ndarray:
    """The pinhole ``image`` (intrinsics ``K``) as a plumb_bob lens ``D`` with the same K records it:
    the inverse of :class:`Undistortion`, for tests and benchmarks on distorted input."""
    import cv2

    h, w = image.shape[:2]
    xx, yy = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    raw = np.stack([xx.ravel(), yy.ravel()], axis=1)[:, None, :]
    pinhole = cv2.undistortPoints(raw, K, np.asarray(D, float), P=K).reshape(h, w, 2)
    return cv2.remap(image, pinhole[..., 0], pinhole[..., 1], cv2.INTER_LINEAR)


class ReceivedFrame:
    """A frame as it arrived (``stamp``, ``K``, the image as decoded: ``received``) whose
    ``image``, undistorted where ``undistortion`` is given, is made on first use and once, on
    whichever thread needs it first: the node's worker, or the odometry's prefetch thread
    (``odometry.overlap``). It stands in for a :class:`~epigraph_vo.data.frame.Frame`."""

    __slots__ = ("stamp", "K", "received", "_undistortion", "_image", "_lock")

    def __init__(self, stamp: float, received: np.ndarray, K: np.ndarray, undistortion: Undistortion | None):
        self.stamp, self.K, self.received, self._undistortion = stamp, K, received, undistortion
        self._image = received if undistortion is None else None
        self._lock = threading.Lock()

    @property
    def image(self) -> np.ndarray:
        if self._image is None:
            with self._lock:
                if self._image is None:
                    self._image = self._undistortion(self.received)
        return self._image
