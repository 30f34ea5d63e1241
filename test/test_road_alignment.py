"""road_alignment.ground_height_direct on a rendered street, under the true pose: the road's height
to a few per cent at 1 and 5 frames apart (where the matched road gives no fit), nothing from an
image with no texture, and ``odometry.road_direct`` deciding whether the odometry uses it."""
import numpy as np
import pytest

from epigraph_vo import config
from epigraph_vo.geometry import invert
from epigraph_vo.odometry.road_alignment import ground_height_direct

CAMERA_HEIGHT = 1.65  # the renderer's, and odometry.camera_height_m's default


@pytest.fixture(scope="module")
def street(tmp_path_factory):
    from epigraph_vo import cli
    from epigraph_vo.data.kitti import KittiSequence

    root = tmp_path_factory.mktemp("road")
    assert cli.main(["render", "--out", str(root / "kitti"), "--frames", "16", "--seed", "5",
                     "--size", "640", "192"]) == 0
    return KittiSequence(root / "kitti" / "sequences" / "00")


def _pair(street, i, j):
    T21 = invert(street.poses[j]) @ street.poses[i]
    baseline = float(np.linalg.norm(T21[:3, 3]))
    return street.image(i), street.image(j), T21[:3, :3], T21[:3, 3] / baseline, baseline


@pytest.mark.parametrize("gap, median_tol", [(1, 0.05), (5, 0.05), (10, 0.08)])
def test_the_road_height_under_the_true_pose_to_a_few_percent(street, gap, median_tol):
    """Every pair ``gap`` frames apart within 12 % of the true height, their median within 5 %
    (8 % at 10 frames, 9.5 m: the near road of image 2 is 15-25 m ahead in image 1)."""
    ratios = []
    for i in range(0, len(street) - gap, 2):
        img1, img2, R, t, baseline = _pair(street, i, i + gap)
        fit = ground_height_direct(img1, img2, street.K, street.K, R, t, min_y=0.1,
                                   camera_height_m=CAMERA_HEIGHT)
        assert fit is not None and fit.method == "direct" and fit.rel_sigma > 0
        ratios.append(fit.height * baseline / CAMERA_HEIGHT)
    assert np.all(np.abs(np.log(ratios)) < np.log(1.12)), ratios
    assert np.median(ratios) == pytest.approx(1.0, abs=median_tol)


def test_no_texture_or_no_road_in_view_gives_no_fit(street):
    img1, img2, R, t, _ = _pair(street, 0, 5)
    flat = np.full_like(img1, 128)
    assert ground_height_direct(flat, flat, street.K, street.K, R, t, min_y=0.1,
                                camera_height_m=CAMERA_HEIGHT) is None
    # min_y beyond the image's bottom row: no road pixels to compare
    assert ground_height_direct(img1, img2, street.K, street.K, R, t, min_y=0.9,
                                camera_height_m=CAMERA_HEIGHT) is None


def test_road_direct_gives_the_odometry_its_first_length_at_half_a_second(street):
    """Frames 0, 5 and 10 (0.5 s apart): no road point is matched at that baseline, so with
    ``road_direct: none`` the first step is the prior speed's (10 m/s, 5 m), and with the default
    ``fallback`` the aligned road's, within 10 % of the true length."""
    from epigraph_vo.data.frame import Frame
    from epigraph_vo.odometry import VisualOdometry

    def first_step(mode):
        cfg = config.from_dict({"solver": {"method": "magsac"}, "odometry": {"road_direct": mode}})
        vo = VisualOdometry(cfg)
        est = [vo.process(Frame(street[i].stamp, street[i].image, street.K)) for i in (0, 5)]
        assert not est[1].lost
        return float(np.linalg.norm(est[1].T_odom_cam[:3, 3]))

    true = float(np.linalg.norm(street.poses[5][:3, 3] - street.poses[0][:3, 3]))
    assert first_step("none") == pytest.approx(10.0 * (street[5].stamp - street[0].stamp), rel=1e-6)
    assert first_step("fallback") == pytest.approx(true, rel=0.1)
    assert abs(first_step("fallback") - true) < abs(first_step("none") - true)


def test_a_camera_pitched_down_is_measured_with_the_pitch_its_motion_shows():
    """The street seen by a camera pitched 4 deg down, 1 frame apart. The car moves along the
    road, so ``motion_pitch_deg`` of the true pose reads the 4 deg; with it the height is the
    true one, and taking the camera as level errs."""
    from epigraph_vo.data.render import StreetSequence
    from epigraph_vo.geometry import make_pose, so3_exp
    from epigraph_vo.odometry.road_alignment import RoadPitch, motion_pitch_deg

    seq = StreetSequence(2, seed=5)
    tilt = make_pose(so3_exp([-np.radians(4.0), 0.0, 0.0]), np.zeros(3))  # z -> [0, sin 4, cos 4]: down
    poses = [T @ tilt for T in seq.poses_scene]
    images = [np.clip(255 * seq.renderer.render(T), 0, 255).astype(np.uint8) for T in poses]
    T21 = invert(poses[1]) @ poses[0]
    baseline = float(np.linalg.norm(T21[:3, 3]))
    R, t = T21[:3, :3], T21[:3, 3] / baseline
    assert motion_pitch_deg(R, t) == pytest.approx(4.0, abs=0.5)
    assert motion_pitch_deg(R, -t) == pytest.approx(motion_pitch_deg(R, t))  # reversing alike
    pitch = RoadPitch()
    assert pitch.pitch_deg == 0.0
    pitch.add(R, np.zeros(3))  # no motion: no pitch, and the median stays clean
    assert np.isnan(motion_pitch_deg(R, np.zeros(3))) and pitch.pitch_deg == 0.0
    for _ in range(3):
        pitch.add(R, t)
    heights = {p: ground_height_direct(images[0], images[1], seq.K, seq.K, R, t, min_y=0.1,
                                       camera_height_m=CAMERA_HEIGHT, pitch_deg=p).height * baseline
               for p in (0.0, pitch.pitch_deg)}
    assert heights[pitch.pitch_deg] == pytest.approx(CAMERA_HEIGHT, rel=0.05)
    assert abs(heights[0.0] - CAMERA_HEIGHT) > 2 * abs(heights[pitch.pitch_deg] - CAMERA_HEIGHT)


def test_a_candidate_plane_through_camera_2_gives_no_error():
    """Camera 2 a little above camera 1 (t against the road's normal), so that one candidate
    height puts the plane through camera 2 and its homography is singular: the fit answers or
    gives None, it never raises."""
    from epigraph_vo.odometry import road_alignment as ra

    img = np.random.default_rng(0).integers(0, 255, (192, 640), dtype=np.uint8)
    K = np.array([[370.0, 0, 320], [0, 370.0, 96], [0, 0, 1]])
    d = float(np.exp(np.linspace(*np.log(ra.ROAD_HEIGHTS), ra.ROAD_COARSE_STEPS)[10]))  # a candidate
    t = np.array([0.0, -d, np.sqrt(1 - d * d)])  # n . t = -d: det(I + t n^T / d) = 0
    fit = ground_height_direct(img, img, K, K, np.eye(3), t, min_y=0.1, camera_height_m=1.65)
    assert fit is None or np.isfinite(fit.height)


def test_a_weaker_correlation_is_a_less_sure_fit(street):
    """The aligned fit's sigma is ROAD_REL_SIGMA where its best correlation is sure (0.7 and
    above) and grows below it: the fits of a street blurred out of focus in image 2 correlate
    less, and are weighed less by the speed filter."""
    import cv2

    from epigraph_vo.odometry.road_alignment import ROAD_REL_SIGMA, ROAD_SURE_NCC, _rel_sigma

    assert _rel_sigma(0.95) == _rel_sigma(ROAD_SURE_NCC) == ROAD_REL_SIGMA
    assert ROAD_REL_SIGMA < _rel_sigma(0.6) < _rel_sigma(0.4)
    img1, img2, R, t, _ = _pair(street, 0, 1)
    sure = ground_height_direct(img1, img2, street.K, street.K, R, t, min_y=0.1, camera_height_m=CAMERA_HEIGHT)
    noisy = np.clip(img2 + np.random.default_rng(0).normal(0, 60, img2.shape), 0, 255).astype(np.uint8)
    weak = ground_height_direct(img1, cv2.GaussianBlur(noisy, (0, 0), 1.0), street.K, street.K, R, t, min_y=0.1,
                                camera_height_m=CAMERA_HEIGHT)
    assert sure is not None and weak is not None
    assert sure.rel_sigma < weak.rel_sigma
