"""sensor_msgs/Image and CompressedImage -> grey pixels, for any message object with their fields.

One decoder for the node (rclpy messages) and the bag reader (rosbags messages): both carry
``height``, ``width``, ``step``, ``encoding`` and ``data``, so the row stride and the colour
conversion are handled in one place. The encodings are those of ``sensor_msgs/image_encodings``
a camera driver or a simulator publishes: grey, colour with or without alpha, a raw Bayer
mosaic (demosaiced as ``cv_bridge`` does), packed YUV 4:2:2 (its Y plane is the grey image), and
16-bit grey (thermal and machine-vision cameras, often 12 or 14 bits used), stretched to 8 bits
between its own 0.5 and 99.5 percentiles as a thermal viewer's automatic gain does (SIFT and the
other matchers are invariant to that affine change of each frame's intensities).
"""
from __future__ import annotations

import numpy as np

from epigraph_vo.errors import EpigraphError

# encoding -> OpenCV's conversion to grey (the encodings not here are grey already, or YUV)
_COLOUR = {"bgr8": "BGR2GRAY", "8UC3": "BGR2GRAY", "rgb8": "RGB2GRAY", "bgra8": "BGRA2GRAY",
           "8UC4": "BGRA2GRAY", "rgba8": "RGBA2GRAY",
           # OpenCV names a Bayer pattern by its second row's first two pixels (cv_bridge's table)
           "bayer_rggb8": "BayerBG2GRAY", "bayer_bggr8": "BayerRG2GRAY",
           "bayer_gbrg8": "BayerGR2GRAY", "bayer_grbg8": "BayerGB2GRAY"}
_YUV422_Y = {"yuv422": 1, "uyvy": 1, "yuv422_yuy2": 0, "yuyv": 0}  # where Y sits in each 2 bytes
_GREY16 = ("mono16", "16UC1")
STRETCH_PERCENTILES = (0.5, 99.5)  # 16-bit grey: the range mapped onto 0-255
BYTES_PER_PIXEL = {"mono8": 1, "8UC1": 1, "mono16": 2, "16UC1": 2, "bgr8": 3, "8UC3": 3, "rgb8": 3, "bgra8": 4, "8UC4": 4, "rgba8": 4,
            **{name: 1 for name in _COLOUR if name.startswith("bayer")}, **{name: 2 for name in _YUV422_Y}}


class ImageMessageError(EpigraphError):
    """An image message in an unsupported encoding or with an inconsistent layout."""


def decode_image(msg) -> np.ndarray:
    """sensor_msgs Image (the encodings of :data:`BYTES_PER_PIXEL`) -> ``uint8 [H, W]`` grey,
    honouring the row ``step``."""
    pixel_bytes = BYTES_PER_PIXEL.get(msg.encoding)
    if pixel_bytes is None:
        raise ImageMessageError(f"image encoding {msg.encoding!r} is not supported (use {', '.join(BYTES_PER_PIXEL)})")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h <= 0 or w <= 0:  # OpenCV's colour conversion would assert on it, in the caller's thread
        raise ImageMessageError(f"a {w}x{h} {msg.encoding} image has no pixels")
    data = np.asarray(msg.data, np.uint8)
    if step < w * pixel_bytes or data.size < h * step:
        raise ImageMessageError(f"a {w}x{h} {msg.encoding} image has step {step} and {data.size} bytes")
    rows = data[:h * step].reshape(h, step)[:, :w * pixel_bytes]
    if msg.encoding in _YUV422_Y:
        return rows[:, _YUV422_Y[msg.encoding]::2].copy()
    if msg.encoding in _GREY16:
        return _stretch(np.ascontiguousarray(rows).view(">u2" if msg.is_bigendian else "<u2"))
    if msg.encoding not in _COLOUR:  # grey
        return rows.copy()
    import cv2

    # 8-bit colour (a byte a channel), or a Bayer mosaic of one byte a pixel
    image = rows.reshape(h, w, pixel_bytes) if pixel_bytes > 1 else np.ascontiguousarray(rows)
    return cv2.cvtColor(image, getattr(cv2, "COLOR_" + _COLOUR[msg.encoding]))


def _stretch(image: np.ndarray) -> np.ndarray:
    """16-bit grey -> 8 bits, linearly between the image's :data:`STRETCH_PERCENTILES`."""
    lo, hi = np.percentile(image[::4, ::4], STRETCH_PERCENTILES)  # a subsample: 1 ms, not 10
    scale = 255.0 / max(float(hi - lo), 1.0)
    return np.clip((image.astype(np.float32) - float(lo)) * scale, 0, 255).astype(np.uint8)


def decode_compressed(msg) -> np.ndarray:
    """sensor_msgs CompressedImage (jpeg, png: image_transport's ``compressed``) -> ``uint8 [H, W]`` grey."""
    import cv2

    data = np.asarray(msg.data, np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE) if data.size else None
    if image is None:
        raise ImageMessageError(f"a compressed image ({msg.format!r}, {data.size} bytes) cannot be decoded")
    return image
