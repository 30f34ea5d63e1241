"""sensor_msgs/Image -> grey: the row step, the colour orders, and layouts that are refused
(ImageMessageError, which the node logs as a throttled warning and the bag reader reports)."""
import numpy as np
import pytest
from sensor_msgs.msg import Image

from epigraph_vo.data.image_msg import ImageMessageError, decode_image


def message(encoding, pixels: np.ndarray, pad: int = 0) -> Image:
    h, w = pixels.shape[:2]
    rows = pixels.reshape(h, -1)
    step = rows.shape[1] + pad
    data = np.zeros((h, step), np.uint8)
    data[:, :rows.shape[1]] = rows
    return Image(encoding=encoding, height=h, width=w, step=step, data=data.tobytes())


def test_a_padded_row_step_and_both_colour_orders_decode_to_the_same_grey():
    rng = np.random.default_rng(0)
    bgr = rng.integers(0, 256, (6, 5, 3), dtype=np.uint8)
    from_bgr = decode_image(message("bgr8", bgr, pad=3))
    from_rgb = decode_image(message("rgb8", bgr[:, :, ::-1].copy(), pad=1))
    assert from_bgr.shape == (6, 5) and np.array_equal(from_bgr, from_rgb)
    grey = bgr[:, :, 0]
    assert np.array_equal(decode_image(message("mono8", grey, pad=2)), grey)


@pytest.mark.parametrize("encoding", ["mono8", "bgr8", "rgb8"])
@pytest.mark.parametrize("height, width", [(0, 0), (2, 0), (0, 4)])
def test_an_image_with_no_pixels_is_refused_not_an_opencv_assertion(encoding, height, width):
    with pytest.raises(ImageMessageError, match="no pixels"):
        decode_image(Image(encoding=encoding, height=height, width=width, step=3 * width))


def test_an_unsupported_encoding_or_too_few_bytes_is_refused():
    with pytest.raises(ImageMessageError, match="'mono16' is not supported"):
        decode_image(Image(encoding="mono16", height=2, width=2, step=4, data=bytes(8)))
    with pytest.raises(ImageMessageError, match="step 6 and 6 bytes"):
        decode_image(Image(encoding="bgr8", height=2, width=2, step=6, data=bytes(6)))
