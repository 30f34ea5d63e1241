"""Lens distortion removed as image_proc does: bright dots drawn where a distorted lens images a
grid of rays land, after the undistortion, where the pinhole camera P images those rays."""
import cv2
import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo

from epigraph_vo.data.undistortion import (EQUIDISTANT, PLUMB_BOB, RATIONAL_POLYNOMIAL, Undistortion,
                                           UndistortionError, camera_model, is_distorted)

W, H = 640, 480
K = np.array([[420.0, 0.0, 322.0], [0.0, 421.0, 238.0], [0.0, 0.0, 1.0]])
P = np.array([[380.0, 0.0, 318.0, 0.0], [0.0, 380.0, 241.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
DISTORTIONS = {
    PLUMB_BOB: [-0.28, 0.09, 0.0008, -0.0005, 0.0],  # a typical wide-angle automotive lens
    RATIONAL_POLYNOMIAL: [-0.25, 0.07, 0.0005, 0.0003, 0.0, 0.02, -0.01, 0.005],
    EQUIDISTANT: [-0.03, 0.004, -0.002, 0.0005],
}


def info(model: str, d, p=P) -> CameraInfo:
    return CameraInfo(width=W, height=H, distortion_model=model, d=list(d), k=K.reshape(-1).tolist(),
                      r=np.eye(3).reshape(-1).tolist(), p=np.asarray(p).reshape(-1).tolist())


def rays() -> np.ndarray:
    """Unit-depth rays that P images inside the frame, 50 px from its border at the corners."""
    u, v = np.meshgrid(np.linspace(60, W - 60, 7), np.linspace(60, H - 60, 5))
    pix = np.stack([u.ravel(), v.ravel(), np.ones(u.size)], axis=1)
    return (np.linalg.inv(P[:, :3]) @ pix.T).T


def dots_image(points: np.ndarray, sigma: float = 1.5) -> np.ndarray:
    yy, xx = np.mgrid[0:H, 0:W]
    image = np.zeros((H, W))
    for x, y in points:
        image += 250.0 * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * sigma**2))
    return np.clip(image, 0, 255).astype(np.uint8)


def centroid(image: np.ndarray, x: float, y: float, r: int = 6) -> np.ndarray:
    x0, y0 = int(round(x)), int(round(y))
    patch = image[y0 - r:y0 + r + 1, x0 - r:x0 + r + 1].astype(float)
    yy, xx = np.mgrid[y0 - r:y0 + r + 1, x0 - r:x0 + r + 1]
    return np.array([(patch * xx).sum(), (patch * yy).sum()]) / patch.sum()


@pytest.mark.parametrize("model", list(DISTORTIONS))
def test_dots_seen_through_a_distorted_lens_land_on_the_pinhole_projection(model):
    d = np.array(DISTORTIONS[model])
    X = rays()
    if model == EQUIDISTANT:
        seen, _ = cv2.fisheye.projectPoints(X[:, None, :], np.zeros(3), np.zeros(3), K, d)
    else:
        seen, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K, d)
    seen = seen.reshape(-1, 2)
    assert np.all((seen > 8) & (seen < [W - 8, H - 8])), "the test's dots leave the raw frame"
    pinhole = (P[:, :3] @ X.T).T
    pinhole = pinhole[:, :2] / pinhole[:, 2:]
    raw = dots_image(seen)
    undistortion = Undistortion(camera_model(info(model, d)))
    assert np.allclose(undistortion.K, P[:, :3])
    rectified = undistortion(raw)
    found = np.array([centroid(rectified, x, y) for x, y in pinhole])
    assert np.max(np.linalg.norm(found - pinhole, axis=1)) < 0.15  # px (0.04-0.06 measured)
    # without it the same dots lie far off the pinhole model at the corners
    assert np.max(np.linalg.norm(seen - pinhole, axis=1)) > 8.0


def test_no_distortion_needs_no_undistortion_and_an_unset_p_keeps_k():
    assert not is_distorted(camera_model(info(PLUMB_BOB, [0.0] * 5)))
    assert is_distorted(camera_model(info(PLUMB_BOB, DISTORTIONS[PLUMB_BOB])))
    undistortion = Undistortion(camera_model(info(PLUMB_BOB, DISTORTIONS[PLUMB_BOB], p=np.zeros((3, 4)))))
    assert np.allclose(undistortion.K, K)


def test_an_unknown_model_a_missing_size_and_a_wrong_image_size_are_refused():
    with pytest.raises(UndistortionError, match="'kannala_brandt' is not supported"):
        Undistortion(camera_model(info("kannala_brandt", [0.1, 0.0, 0.0, 0.0])))
    unsized = info(PLUMB_BOB, DISTORTIONS[PLUMB_BOB])
    unsized.width = 0
    with pytest.raises(UndistortionError, match="no image size"):
        Undistortion(camera_model(unsized))
    undistortion = Undistortion(camera_model(info(PLUMB_BOB, DISTORTIONS[PLUMB_BOB])))
    with pytest.raises(UndistortionError, match="a 320x240 image, but camera_info is for 640x480"):
        undistortion(np.zeros((240, 320), np.uint8))
