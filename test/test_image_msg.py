"""sensor_msgs/Image -> grey: the row step, every encoding a camera driver or a simulator
publishes (grey in 8 and 16 bits, colour with and without alpha, Bayer mosaics, packed YUV
4:2:2), and layouts
that are refused (ImageMessageError, which the node logs as a throttled warning and the bag
reader reports)."""
import cv2
import numpy as np
import pytest
from sensor_msgs.msg import CompressedImage, Image

from epigraph_vo.data.image_msg import BYTES_PER_PIXEL, ImageMessageError, decode_compressed, decode_image

H, W = 40, 60
yy, xx = np.mgrid[0:H, 0:W]
BGR = np.stack([(xx * 4) % 256, (yy * 6) % 256, ((xx + yy) * 2) % 256], axis=2).astype(np.uint8)
GREY = cv2.cvtColor(BGR, cv2.COLOR_BGR2GRAY)


def message(encoding, pixels: np.ndarray, pad: int = 0, width: int | None = None) -> Image:
    h = pixels.shape[0]
    rows = pixels.reshape(h, -1)
    step = rows.shape[1] + pad
    data = np.zeros((h, step), np.uint8)
    data[:, :rows.shape[1]] = rows
    return Image(encoding=encoding, height=h, width=width or pixels.shape[1], step=step, data=data.tobytes())


def mosaic(pattern: str) -> np.ndarray:
    """The raw sensor of a colour camera behind a ``pattern`` (rggb, ...) Bayer filter."""
    rgb, out = BGR[:, :, ::-1], np.zeros((H, W), np.uint8)
    for (dy, dx), colour in zip([(0, 0), (0, 1), (1, 0), (1, 1)], pattern):
        out[dy::2, dx::2] = rgb[dy::2, dx::2, "rgb".index(colour)]
    return out


def yuv422(y_first: bool) -> np.ndarray:
    """Packed 4:2:2 of GREY as Y, with an arbitrary chroma: YUYV (y_first) or UYVY."""
    packed = np.full((H, 2 * W), 97, np.uint8)
    packed[:, (0 if y_first else 1)::2] = GREY
    return packed


def test_a_padded_row_step_and_every_colour_order_decode_to_the_same_grey():
    alpha = np.full((H, W, 1), 255, np.uint8)
    colour = {"bgr8": BGR, "8UC3": BGR, "rgb8": BGR[:, :, ::-1], "bgra8": np.concatenate([BGR, alpha], 2),
              "8UC4": np.concatenate([BGR, alpha], 2), "rgba8": np.concatenate([BGR[:, :, ::-1], alpha], 2)}
    for pad, (encoding, pixels) in enumerate(colour.items()):
        assert np.array_equal(decode_image(message(encoding, pixels, pad=pad)), GREY), encoding
    for encoding in ("mono8", "8UC1"):
        assert np.array_equal(decode_image(message(encoding, GREY, pad=2)), GREY)


@pytest.mark.parametrize("pattern", ["rggb", "bggr", "gbrg", "grbg"])
def test_a_bayer_mosaic_is_demosaiced_to_the_scenes_grey(pattern):
    grey = decode_image(message(f"bayer_{pattern}8", mosaic(pattern), pad=4)).astype(float)
    inner = (slice(2, -2), slice(2, -2))
    assert np.abs(grey[inner] - GREY[inner]).mean() < 1.0  # a wrong pattern is 6-13 grey levels off


@pytest.mark.parametrize("encoding, y_first", [("yuv422", False), ("uyvy", False), ("yuv422_yuy2", True),
                                               ("yuyv", True)])
def test_packed_yuv422_gives_its_y_plane(encoding, y_first):
    assert np.array_equal(decode_image(message(encoding, yuv422(y_first), pad=6, width=W)), GREY)


@pytest.mark.parametrize("encoding", ["mono16", "16UC1"])
@pytest.mark.parametrize("bigendian", [False, True])
def test_16_bit_grey_is_stretched_between_its_percentiles(encoding, bigendian):
    """A 12-bit thermal frame in 16 bits (values 1000-1800 of 4095): plain 8-bit truncation would
    leave it 3 grey levels wide; stretched, it spans 0-255 and keeps its order."""
    frame = (1000 + 800 * (GREY.astype(np.float64) / 255.0)).astype(np.uint16)
    data = frame.astype(">u2" if bigendian else "<u2").view(np.uint8)
    msg = message(encoding, data, pad=2, width=W)
    msg.is_bigendian = bigendian
    grey = decode_image(msg)
    assert grey.min() <= 3 and grey.max() >= 252
    assert np.corrcoef(grey.ravel().astype(float), frame.ravel().astype(float))[0, 1] > 0.99
    flat = message(encoding, np.full((H, W), 1234, "<u2").view(np.uint8), width=W)
    assert np.all(decode_image(flat) == 0)  # a flat frame is not a division by zero


def test_every_encoding_named_is_decoded():
    assert set(BYTES_PER_PIXEL) == {"mono8", "8UC1", "mono16", "16UC1", "bgr8", "8UC3", "rgb8", "bgra8", "8UC4", "rgba8", "bayer_rggb8",
                             "bayer_bggr8", "bayer_gbrg8", "bayer_grbg8", "yuv422", "uyvy", "yuv422_yuy2", "yuyv"}


@pytest.mark.parametrize("encoding", ["mono8", "bgr8", "rgb8", "bayer_rggb8", "yuv422"])
@pytest.mark.parametrize("height, width", [(0, 0), (2, 0), (0, 4)])
def test_an_image_with_no_pixels_is_refused_not_an_opencv_assertion(encoding, height, width):
    with pytest.raises(ImageMessageError, match="no pixels"):
        decode_image(Image(encoding=encoding, height=height, width=width, step=3 * width))


def test_an_unsupported_encoding_or_too_few_bytes_is_refused():
    with pytest.raises(ImageMessageError, match="'32FC1' is not supported"):  # a depth image
        decode_image(Image(encoding="32FC1", height=2, width=2, step=8, data=bytes(16)))
    with pytest.raises(ImageMessageError, match="step 6 and 6 bytes"):
        decode_image(Image(encoding="bgr8", height=2, width=2, step=6, data=bytes(6)))
    with pytest.raises(ImageMessageError, match="step 3 and 12 bytes"):
        decode_image(Image(encoding="yuv422", height=4, width=2, step=3, data=bytes(12)))


def test_a_compressed_image_decodes_and_a_corrupt_one_is_refused():
    ok, png = cv2.imencode(".png", BGR)
    grey = decode_compressed(CompressedImage(format="png", data=png.tobytes()))
    assert np.abs(grey.astype(int) - GREY).max() <= 1  # the codec's own rounding of the grey
    with pytest.raises(ImageMessageError, match=r"a compressed image \('jpeg', 5 bytes\) cannot be decoded"):
        decode_compressed(CompressedImage(format="jpeg", data=b"\xff\xd8abc"))
    with pytest.raises(ImageMessageError, match="0 bytes"):
        decode_compressed(CompressedImage(format="jpeg"))
