"""sensor_msgs/Image -> grey pixels, for any message object with the Image fields.

One decoder for the node (rclpy messages) and the bag reader (rosbags messages): both carry
``height``, ``width``, ``step``, ``encoding`` and ``data``, so the row stride and the colour
conversion are handled in one place.
"""
from __future__ import annotations

import numpy as np

from epigraph_vo.errors import EpigraphError

CHANNELS = {"mono8": 1, "bgr8": 3, "rgb8": 3}  # the encodings the odometry reads


class ImageMessageError(EpigraphError):
    """An image message in an unsupported encoding or with an inconsistent layout."""


def decode_image(msg) -> np.ndarray:
    """sensor_msgs Image (mono8, bgr8, rgb8) -> ``uint8 [H, W]`` grey, honouring the row ``step``."""
    channels = CHANNELS.get(msg.encoding)
    if channels is None:
        raise ImageMessageError(f"image encoding {msg.encoding!r} is not supported (use {', '.join(CHANNELS)})")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h <= 0 or w <= 0:  # OpenCV's colour conversion would assert on it, in the caller's thread
        raise ImageMessageError(f"a {w}x{h} {msg.encoding} image has no pixels")
    data = np.asarray(msg.data, np.uint8)
    if step < w * channels or data.size < h * step:
        raise ImageMessageError(f"a {w}x{h} {msg.encoding} image has step {step} and {data.size} bytes")
    image = data[:h * step].reshape(h, step)[:, :w * channels].reshape(h, w, channels)
    if channels == 1:
        return image[:, :, 0].copy()
    import cv2

    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY if msg.encoding == "bgr8" else cv2.COLOR_RGB2GRAY)
