"""The odometry core on a rendered street sequence: accuracy, keyframes, and tracking loss."""
import numpy as np
import pytest

from epigraph_vo import config
from epigraph_vo.data.frame import Frame
from epigraph_vo.evaluation import evaluate
from epigraph_vo.odometry import VisualOdometry
from epigraph_vo.odometry.scale import ScalePolicy


@pytest.fixture(scope="module")
def street(tmp_path_factory):
    from epigraph_vo import cli
    from epigraph_vo.data.kitti import KittiSequence

    root = tmp_path_factory.mktemp("street")
    assert cli.main(["render", "--out", str(root / "kitti"), "--frames", "24", "--seed", "5"]) == 0
    return KittiSequence(root / "kitti" / "sequences" / "00")


def classical(**odometry):
    return config.from_dict({"solver": {"method": "magsac"}, "odometry": odometry})


def test_tracks_a_rendered_street_with_low_drift(street):
    vo = VisualOdometry(classical())
    estimates = [vo.process(street[i]) for i in range(len(street))]
    assert not any(e.lost for e in estimates)
    assert estimates[0].is_keyframe and sum(e.is_keyframe for e in estimates) >= 4
    poses = np.stack([e.T_odom_cam for e in estimates])
    np.testing.assert_allclose(poses[0], np.eye(4))
    result = evaluate(street.poses, poses, "sim3")
    assert result.to_dict()["dre_mean"] < 0.5  # degrees per frame
    assert result.to_dict()["ate_rmse"] < 0.05 * result.to_dict()["length_m"]
    assert all(np.all(np.linalg.eigvalsh(e.covariance) >= 0) for e in estimates)
    assert {"matching", "total"} <= set(estimates[5].timing_ms)


def test_tracking_loss_predicts_flags_and_recovers(street):
    vo = VisualOdometry(classical())
    good = [vo.process(street[i]) for i in range(6)]
    black = Frame(street[6].stamp, np.zeros_like(street[6].image), street.K)
    lost = vo.process(black)
    assert lost.lost and "contrast" in lost.message
    assert lost.covariance[0, 0] >= 1e5
    # constant velocity: the predicted step repeats the last good one
    last_step = np.linalg.inv(good[-2].T_odom_cam) @ good[-1].T_odom_cam
    np.testing.assert_allclose(lost.T_delta[:3, 3], last_step[:3, 3], atol=1e-6)
    t7 = street[7].stamp
    for bad in (Frame(t7, street[7].image, np.full((3, 3), np.nan)),
                Frame(t7 + 0.01, np.zeros((3,), np.uint8), street.K)):
        est = vo.process(bad)
        assert est.lost and np.all(np.isfinite(est.T_odom_cam))
    # a frame that cannot be placed in time is dropped, not given an invented stamp
    assert vo.process(Frame(float("nan"), street[7].image, street.K)) is None
    assert vo.process(object()) is None
    reinit = vo.process(street[8])
    assert reinit.is_keyframe and not reinit.lost
    after = vo.process(street[9])
    assert not after.lost and after.n_inliers > 50


def test_too_few_matches_is_lost_not_an_exception(street):
    vo = VisualOdometry(classical(min_matches=100000))
    vo.process(street[0])
    est = vo.process(street[1])
    assert est.lost and "min_matches" in est.message


def test_reset_starts_again_at_the_origin(street):
    vo = VisualOdometry(classical())
    for i in range(4):
        vo.process(street[i])
    vo.reset()
    first = vo.process(street[10])
    np.testing.assert_allclose(first.T_odom_cam, np.eye(4))


def test_scale_policies():
    from epigraph_vo.odometry.road_plane import GroundHeight

    regressed = ScalePolicy("regressed", 10.0, 1.65, 2.0, 0.0)
    assert regressed.length(0.1) == pytest.approx(1.0)  # no measurement yet: the prior speed
    assert regressed.length(0.1, 0.1, regressed=2.5) == 2.5  # the first measurement is taken whole
    assert regressed.length(0.2, 0.2) == pytest.approx(5.0)  # then the filtered speed, 25 m/s
    assert ScalePolicy("constant_speed", 8.0, 1.65, 2.0, 0.0).length(0.5, regressed=2.5) == pytest.approx(4.0)
    ext = ScalePolicy("external", 8.0, 1.65, 2.0, 0.0)
    assert ext.length(0.5) == pytest.approx(4.0)
    ext.set_external_speed(-3.0)
    assert ext.length(0.5) == pytest.approx(1.5)
    ground = ScalePolicy("ground_plane", 10.0, camera_height_m=1.65, speed_accel_mps2=2.0, speed_accel_time_s=0.0)
    assert ground.length(0.1, 0.1, ground=GroundHeight(1.65 / 0.8, 0.01)) == pytest.approx(0.8)


def test_the_speed_filter_weighs_a_road_fit_by_its_sigma_and_refuses_a_wild_one():
    """8 m/s measured surely; 8.5 m/s a frame later moves the speed by the Kalman gain: much when
    that fit is as sure as the filter, little when it is ten times less sure. 30 m/s, far outside
    the filter's sigma, is refused three times and taken the fourth: the motion did change."""
    from epigraph_vo.odometry.road_plane import GroundHeight
    from epigraph_vo.odometry.scale import GATE_SIGMAS, MAX_REFUSED

    def filtered(rel_sigma_second):
        f = ScalePolicy("ground_plane", 10.0, camera_height_m=1.0, speed_accel_mps2=2.0,
                        speed_accel_time_s=0.0)
        f.length(0.1, 0.0, ground=GroundHeight(1.0 / 0.8, 0.035))  # 8 m/s, sigma 0.28 m/s
        f.length(0.1, 0.1, ground=GroundHeight(1.0 / 0.85, rel_sigma_second))  # 8.5 m/s
        return f.speed

    var0 = (0.035 * 8.0) ** 2 + (2.0 * 0.1) ** 2  # after the prediction
    sure = (0.035 * 8.5) ** 2
    assert filtered(0.035) == pytest.approx(8.0 + 0.5 * var0 / (var0 + sure))
    assert 8.0 < filtered(0.35) < 8.05 < 8.2 < filtered(0.035)

    f = ScalePolicy("ground_plane", 10.0, camera_height_m=1.0, speed_accel_mps2=2.0,
                    speed_accel_time_s=0.0)
    f.length(0.1, 0.0, ground=GroundHeight(1.0 / 0.8, 0.035))
    wild = GroundHeight(1.0 / 3.0, 0.035)  # 30 m/s, about 20 of the filter's sigmas
    assert (22.0 / np.sqrt(var0 + sure)) > GATE_SIGMAS
    for k in range(MAX_REFUSED):
        assert f.length(0.1, 0.1 * (k + 1), ground=wild) == pytest.approx(0.8, rel=1e-9)
    assert f.length(0.1, 0.1 * (MAX_REFUSED + 1), ground=wild) == pytest.approx(3.0)
    f.reset()
    assert f.speed == 10.0  # the prior again


def test_a_fit_a_factor_off_is_refused_where_the_filter_is_unsure_in_metres_per_second():
    """1.0 s between frames: the filter's speed of 9 m/s is unsure by 4 m/s (the acceleration of
    a second), so a road fit of 0.45 m/s with its 0.08 m/s sigma lies within 3 sigmas in m/s. As a
    ratio it is 20x, 6 relative sigmas off: it is refused, and 8 m/s is taken."""
    from epigraph_vo.odometry.road_plane import GroundHeight

    f = ScalePolicy("ground_plane", 10.0, camera_height_m=1.0, speed_accel_mps2=4.0, speed_accel_time_s=0.0)
    f.length(1.0, 0.0, ground=GroundHeight(1.0 / 9.0, 0.045))
    sd = np.hypot(0.045 * 9.0, 4.0)  # after the prediction to t = 1 s
    assert abs(0.45 - 9.0) < 3 * np.hypot(sd, 0.18 * 0.45)  # the gate in m/s alone would take it
    assert f.length(1.0, 1.0, ground=GroundHeight(1.0 / 0.45, 0.18)) == pytest.approx(9.0)
    assert 8.0 < f.length(1.0, 2.0, ground=GroundHeight(1.0 / 8.0, 0.045)) < 8.2


def test_a_weak_aligned_fit_far_off_is_refused_as_more_likely_gross_than_good():
    """Two seconds after its last measurement, the filter's 29.4 m/s is unsure by 8.1 m/s. An
    aligned fit of 12.9 m/s at a correlation of 0.43 (a kind of fit that is gross 42 % of the
    time, and its sigma 18 %) lies within the gates in m/s and as a ratio, but is more likely a
    gross error than a good fit: it is refused. The same length from a sure fit is taken, and so
    is the weak fit where it agrees with the filter."""
    from epigraph_vo.odometry.road_alignment import _gross_share, _rel_sigma
    from epigraph_vo.odometry.road_plane import GroundHeight

    def after(fit):
        f = ScalePolicy("ground_plane", 10.0, camera_height_m=1.0, speed_accel_mps2=4.0, speed_accel_time_s=0.0)
        f.length(1.0, 0.0, ground=GroundHeight(1.0 / 29.4, 0.045))
        return f.length(1.0, 2.0, ground=fit)

    gross = _gross_share(0.43)
    assert gross == pytest.approx(0.418)
    assert _gross_share(0.7) == 0.0 and _gross_share(0.3) > _gross_share(0.5) > 0.0
    weak = GroundHeight(1.0 / 12.9, _rel_sigma(0.43), "direct", 0.43, gross)
    assert after(weak) == pytest.approx(29.4)
    assert after(weak._replace(gross=0.0)) < 20.0  # what the gates alone do
    assert 27.0 < after(GroundHeight(1.0 / 27.0, _rel_sigma(0.43), "direct", 0.43, gross)) < 29.4


def test_a_weak_first_fit_far_from_the_prior_is_refused_and_a_sure_one_taken():
    """The sample bag at 1.0 s: the first aligned fit, 0.33 m/s at a correlation of 0.39, was
    taken as the speed while the car drove at 10.7 m/s. Judged against the 10 m/s prior (unsure
    by a factor e) it is more likely gross than good: the prior stays. The same length from a
    sure fit, and a weak fit near the prior, are taken."""
    from epigraph_vo.odometry.road_alignment import _gross_share, _rel_sigma
    from epigraph_vo.odometry.road_plane import GroundHeight

    def first(fit, prior=10.0):
        f = ScalePolicy("ground_plane", prior, camera_height_m=1.0, speed_accel_mps2=4.0, speed_accel_time_s=0.0)
        return f.length(1.0, 0.0, ground=fit), f.measured

    weak = GroundHeight(1.0 / 0.33, _rel_sigma(0.39), "direct", 0.39, _gross_share(0.39))
    assert first(weak) == (pytest.approx(10.0), False)
    assert first(weak, prior=0.0) == (pytest.approx(0.33), True)  # a prior of 0 judges nothing
    assert first(weak._replace(gross=0.0)) == (pytest.approx(0.33), True)
    assert first(weak._replace(height=1.0 / 10.7)) == (pytest.approx(10.7), True)


def test_two_road_fits_of_one_pair_are_taken_in_turn_each_by_its_sigma():
    """``odometry.road_direct: both``: the matched and the aligned road of one pair. Two equally
    sure fits give the speed one fit would give updated twice (their mean, surer); a wild one
    beside a sure one is refused by the gate and leaves the sure one's answer."""
    from epigraph_vo.odometry.road_plane import GroundHeight

    def filtered(*grounds):
        f = ScalePolicy("ground_plane", 10.0, camera_height_m=1.0, speed_accel_mps2=2.0,
                        speed_accel_time_s=0.0)
        f.length(0.1, 0.0, ground=GroundHeight(1.0 / 0.8, 0.035))  # 8 m/s
        f.length(0.1, 0.1, ground=grounds)
        return f.speed

    one, other = GroundHeight(1.0 / 0.85, 0.035), GroundHeight(1.0 / 0.9, 0.035, "direct")
    assert filtered(one) < filtered(one, other) < filtered(other)
    assert filtered(one, GroundHeight(1.0 / 3.0, 0.035, "direct")) == pytest.approx(filtered(one))
    assert filtered() == pytest.approx(8.0)  # none: the speed carries on


def test_the_speed_filter_keeps_an_acceleration_for_speed_accel_time_s():
    """Road fits of a car accelerating at 3 m/s^2 from 12 m/s (1-sigma 5 %, every 0.1 s for 5 s),
    then none (the road out of reach at speed); 20 noise draws. A random-walk speed (time 0) lags
    the acceleration and coasts at that lag; with an acceleration kept for 1 s the mean lag is a
    fraction of it, and once the fits stop the speed goes on by at most the acceleration times 1 s."""
    from epigraph_vo.odometry.road_plane import GroundHeight

    def run(tau, seed):
        noise = np.random.default_rng(seed).normal(0.0, 0.05, 50)
        f = ScalePolicy("ground_plane", 10.0, camera_height_m=1.0, speed_accel_mps2=4.0,
                        speed_accel_time_s=tau)
        for k in range(50):
            v = 12.0 + 3.0 * 0.1 * k
            f.length(0.1, 0.1 * k, ground=GroundHeight(1.0 / (v * 0.1 * (1 + noise[k])), 0.05))
        at_last_fit = f.speed
        for k in range(50, 100):  # coasting: no measurement
            f.length(0.1, 0.1 * k)
        return at_last_fit, f.speed

    true_last = 12.0 + 3.0 * 4.9
    walk = np.array([run(0.0, seed) for seed in range(20)])
    kept = np.array([run(1.0, seed) for seed in range(20)])
    lag_walk, lag_kept = true_last - walk[:, 0].mean(), true_last - kept[:, 0].mean()
    assert lag_walk > 0.5 and abs(lag_kept) < 0.5 * lag_walk
    np.testing.assert_allclose(walk[:, 1], walk[:, 0])  # a random walk coasts at its last speed
    gained = kept[:, 1] - kept[:, 0]
    assert np.all(np.abs(gained) < 4.0 * 1.0) and gained.mean() > 0  # it was accelerating

    f = ScalePolicy("ground_plane", 10.0, camera_height_m=1.0, speed_accel_mps2=4.0, speed_accel_time_s=5.0)
    for k in range(20):  # braking at 5 m/s^2 from 4 m/s, then no fit: the speed stops at 0
        f.length(0.1, 0.1 * k, ground=GroundHeight(1.0 / (max(4.0 - 0.5 * k, 0.5) * 0.1), 0.02))
    assert all(f.length(0.1, 2.0 + 0.1 * k) >= 0.0 for k in range(100)) and f.speed == 0.0


def _road_pair(rng, n_road=300, n_clutter=150, clutter_top=1.0, noise_px=0.0, focal=370.0):
    """Road points 1.65 m below a camera pitched by 2 deg, and clutter above the road, seen
    again after 1.2 m forward and 1 deg of yaw: ``(x1, x2, R, t_unit, true unit-baseline height)``."""
    from epigraph_vo.geometry import invert, make_pose, so3_exp

    pitch = so3_exp([np.radians(2.0), 0, 0])
    road = np.column_stack([rng.uniform(-5, 5, n_road), np.full(n_road, 1.65), rng.uniform(4, 30, n_road)])
    clutter = np.column_stack([rng.uniform(-8, 8, n_clutter), rng.uniform(-3, clutter_top, n_clutter),
                               rng.uniform(5, 40, n_clutter)])
    X1 = np.vstack([road, clutter]) @ pitch.T  # points in the pitched camera 1
    T21 = invert(make_pose(so3_exp([0, np.radians(1.0), 0]), [0.05, 0.0, 1.2]))
    X2 = X1 @ T21[:3, :3].T + T21[:3, 3]
    x1, x2 = X1 / X1[:, 2:3], X2 / X2[:, 2:3]
    x1[:, :2] += rng.normal(0, noise_px / focal, (len(x1), 2))
    x2[:, :2] += rng.normal(0, noise_px / focal, (len(x2), 2))
    baseline = np.linalg.norm(T21[:3, 3])
    return x1, x2, T21[:3, :3], T21[:3, 3] / baseline, 1.65 / baseline


@pytest.mark.parametrize("method", ["inverse_depth", "triangulated"])
def test_ground_height_recovers_the_road_below_a_pitched_camera(method):
    """With the unit-length translation the road is 1.65 / 1.2 below the camera (distance:
    rotation-free), whichever way it is fitted."""
    from epigraph_vo.odometry.road_plane import ground_height_unit

    x1, x2, R, t, true = _road_pair(np.random.default_rng(0))
    fit = ground_height_unit(x1, x2, R, t, min_y=0.02, method=method, focal_px=370.0)
    assert fit.height == pytest.approx(true, rel=1e-3)
    assert 0 <= fit.rel_sigma < 1e-3 and fit.method == method  # noise-free: the fit is sure of it
    assert ground_height_unit(x1[:5], x2[:5], R, t, min_y=0.02, method=method) is None  # too few points


@pytest.mark.parametrize("method", ["inverse_depth", "triangulated"])
def test_ground_min_y_keeps_a_level_band_near_the_horizon_out_of_the_road_fit(method):
    """Far kerbs and car sills 0.45 m above the road (15-60 m ahead, just below the horizon)
    outnumber the near road 4 to 1. With ``odometry.ground_min_y: 0.1`` only the near road is a
    candidate and the fit finds it (with the band alone, none); with the default 0.02 the band
    wins, as it did on 640x192 renders whose road texture is not matched."""
    from epigraph_vo.geometry import invert, make_pose, so3_exp
    from epigraph_vo.odometry.road_plane import ground_height_unit

    rng = np.random.default_rng(4)
    road = np.column_stack([rng.uniform(-4, 4, 60), np.full(60, 1.65), rng.uniform(4, 15, 60)])
    band = np.column_stack([rng.uniform(-10, 10, 240), np.full(240, 1.2), rng.uniform(15, 60, 240)])
    T21 = invert(make_pose(so3_exp([0, np.radians(1.0), 0]), [0.05, 0.0, 1.2]))
    R, baseline = T21[:3, :3], np.linalg.norm(T21[:3, 3])
    t = T21[:3, 3] / baseline

    def seen(X1):
        X2 = X1 @ R.T + T21[:3, 3]
        return X1 / X1[:, 2:3], X2 / X2[:, 2:3]

    assert np.all((band[:, 1] / band[:, 2]) < 0.1)  # the band is all near the horizon
    x1, x2 = seen(np.vstack([road, band]))
    near = ground_height_unit(x1, x2, R, t, min_y=0.1, method=method, focal_px=370.0)
    assert near.height == pytest.approx(1.65 / baseline, rel=1e-3)
    wide = ground_height_unit(x1, x2, R, t, min_y=0.02, method=method, focal_px=370.0)
    assert wide.height == pytest.approx(1.2 / baseline, rel=1e-3)  # the band's plane
    x1, x2 = seen(band)
    assert ground_height_unit(x1, x2, R, t, min_y=0.1, method=method, focal_px=370.0) is None


def test_where_no_plane_holds_to_a_pixel_the_triangulated_fit_answers():
    """A pixel of noise seen at a focal length of 10^5 px is 300 px of image-2 residual: no
    inverse-depth plane has 20 inliers, and the triangulated fit gives the height instead."""
    from epigraph_vo.odometry.road_plane import ground_height_unit

    x1, x2, R, t, true = _road_pair(np.random.default_rng(1), noise_px=1.0)
    fit = ground_height_unit(x1, x2, R, t, min_y=0.02, focal_px=370.0 * 300)
    assert fit.method == "triangulated"
    assert fit.height == pytest.approx(true, rel=0.3)


def test_the_road_fit_sigma_grows_with_the_pixel_noise_and_bounds_its_error():
    """The speed filter weighs each road fit by its own sigma, so that sigma must follow the fit's
    real error: 4x the keypoint noise gives more than twice the sigma, and at SIFT's half pixel
    every one of 40 draws errs by less than 3 of its sigmas (inflated by GROUND_SIGMA_GAIN)."""
    from epigraph_vo.odometry.road_plane import ground_height_unit

    def fits(noise_px):
        out = []
        for seed in range(40):
            x1, x2, R, t, true = _road_pair(np.random.default_rng(seed), noise_px=noise_px)
            fit = ground_height_unit(x1, x2, R, t, min_y=0.02, rng=np.random.default_rng(seed), focal_px=370.0)
            out.append((abs(np.log(fit.height / true)), fit.rel_sigma))
        return np.array(out)

    quarter, half, one = fits(0.25), fits(0.5), fits(1.0)
    assert np.median(one[:, 1]) > 2.0 * np.median(quarter[:, 1])
    assert np.median(quarter[:, 0]) < np.median(half[:, 0]) < np.median(one[:, 0])
    assert np.all(half[:, 0] < 3.0 * half[:, 1])


def test_a_replay_whose_trajectory_cannot_be_aligned_still_writes_its_results(street, tmp_path):
    """Two poses give no Sim(3) alignment: the run keeps its poses and timings, without metrics."""
    from epigraph_vo.apps.pipeline import OdometryPipeline

    frames = [street[i] for i in range(2)]
    gt = (street.stamps[:2], street.poses[:2])
    result = OdometryPipeline(frames, classical(), tmp_path / "run", gt=gt, progress=False).run()
    assert result.metrics is None
    assert (tmp_path / "run" / "trajectory.kitti").read_text().count("\n") == 2
    assert (tmp_path / "run" / "timing.json").is_file() and not (tmp_path / "run" / "metrics.json").exists()


def test_a_lost_pair_is_retried_on_the_previous_frame():
    """In a sharp turn (frames 43, 47, 51 of a turns_highway drive: 13 deg between the first two,
    26 deg to the last) the keyframe 43 and frame 51 share too few matches for min_matches;
    frame 47 shares enough with both. Frame 51 is tracked on frame 47 and becomes a keyframe."""
    from epigraph_vo.data.render import StreetSequence
    from epigraph_vo.geometry import invert, rotation_angle_deg

    seq = StreetSequence(52, seed=3, route="turns_highway")
    frames = [seq[i] for i in (43, 47, 51)]
    cfg = classical(min_matches=230, kf_min_parallax_px=1e6, kf_min_inlier_ratio=0.0,
                    kf_max_gap=100)
    vo = VisualOdometry(cfg)
    first, second, third = (vo.process(f) for f in frames)
    assert not second.lost and not second.is_keyframe and second.keyframe_id == 1
    assert not third.lost and third.is_keyframe, third.message
    assert "retried on the previous frame 2" in third.message and third.keyframe_id == 2
    truth = invert(seq.poses[47]) @ seq.poses[51]
    assert rotation_angle_deg(third.T_kf_cam[:3, :3].T @ truth[:3, :3]) < 0.5


def test_a_pair_that_turns_faster_than_max_rotation_dps_is_not_believed():
    """Frames 43 and 47 of a sharp rendered turn: 13 deg in 0.4 s, 33 deg/s. Under the default
    45 deg/s the pair is tracked; under 20 deg/s it is not believed and, with no other frame to
    retry on, the frame is lost and says why."""
    from epigraph_vo.data.render import StreetSequence

    seq = StreetSequence(48, seed=3, route="turns_highway")
    frames = [seq[i] for i in (43, 47)]
    for dps, lost in ((None, False), (20.0, True)):
        vo = VisualOdometry(classical(**({} if dps is None else {"max_rotation_dps": dps})))
        vo.process(frames[0])
        est = vo.process(frames[1])
        assert est.lost == lost, est.message
    assert "faster than odometry.max_rotation_dps=20" in est.message


def test_a_pose_that_implies_too_fast_a_turn_since_the_last_frame_is_not_believed():
    """Frames 43, 45 and 47 of the sharp rendered turn (6.5 deg between each two), all tracked
    on keyframe 43. Stamped 0, 0.2 and 0.4 s the turn is 33 deg/s throughout and every pose is
    believed. Stamped 0, 0.35 and 0.45 s the pose of the last frame against the keyframe is still
    slow enough (13 deg in 0.45 s), but it turns 6.5 deg in the 0.1 s since the frame before:
    65 deg/s, which no car does, and the solver's pose is refused for it."""
    from epigraph_vo.data.render import StreetSequence

    seq = StreetSequence(48, seed=3, route="turns_highway")
    cfg = classical(kf_min_parallax_px=1e6, kf_min_inlier_ratio=0.0, kf_max_gap=100)
    for stamps, refused in (((0.0, 0.2, 0.4), False), ((0.0, 0.35, 0.45), True)):
        vo = VisualOdometry(cfg)
        frames = [Frame(stamp, seq[i].image, seq[i].K) for stamp, i in zip(stamps, (43, 45, 47))]
        first, second, third = (vo.process(f) for f in frames)
        assert not second.lost and second.keyframe_id == first.keyframe_id, second.message
        said = "since the last frame is faster than odometry.max_rotation_dps=45" in third.message
        assert said == refused, third.message
        if not refused:
            assert not third.lost and third.keyframe_id == first.keyframe_id


def test_where_the_gates_refuse_the_consensus_winner_a_runner_up_tracks_the_turn():
    """A tuning drive 1 s apart as the car leaves a turn (seed 57, frames 82-132 every 10th: the
    last pair turns 7.8 deg after three of 21-31 deg). The network's consensus winner has the
    rotation but its translation flipped: half its inliers lie behind the cameras, a pose of far
    points, and at 4.7 m/s the reverse gate refuses it. The solver's pose on the matches guided
    by the predicted motion is refused too (54 deg off the arc). Then the first pose's runner-up,
    the graph's second hypothesis E1, is believed and has the turn. Without the runners-up the
    odometry went on to the predicted motion, refined on the guided matches: 27.8 deg, a gross
    step."""
    from epigraph_vo.data.render import StreetSequence
    from epigraph_vo.geometry import invert, rotation_angle_deg

    seq = StreetSequence(320, seed=57, route="turns_highway", exposure_jitter=0.05, noise=1.0)
    frames = [Frame(i / 10, seq[i].image, seq[i].K) for i in range(82, 133, 10)]
    true_turn = float(rotation_angle_deg((invert(seq.poses[122]) @ seq.poses[132])[:3, :3]))
    turns, messages = {}, {}
    for runners_up in (True, False):
        vo = VisualOdometry(config.load(None, {"odometry": {"runners_up": runners_up}}))
        *_, last = (vo.process(f) for f in frames)
        assert not last.lost, last.message
        turns[runners_up], messages[runners_up] = float(rotation_angle_deg(last.T_kf_cam[:3, :3])), last.message
        assert last.tracked_by == ("runner-up" if runners_up else "predicted motion")
    assert "the solver's runner-up E1 on the first matches" in messages[True] and "moved backwards at" in messages[True], messages[True]
    assert "the predicted motion refined" in messages[False], messages[False]
    assert abs(turns[True] - true_turn) < 1.0 and abs(turns[False] - true_turn) > 10.0, (true_turn, turns)


def test_a_turn_too_sharp_for_the_speed_is_not_believed():
    """The same 33 deg/s turn: at 5 m/s it takes 2.9 m/s^2 and is tracked; at 30 m/s it would
    take 17 m/s^2, beyond the default ``max_lateral_accel_mps2`` (10), so it is not believed."""
    from epigraph_vo.data.render import StreetSequence

    seq = StreetSequence(48, seed=3, route="turns_highway")
    frames = [seq[i] for i in (43, 47)]
    for speed, lost in ((5.0, False), (30.0, True)):
        vo = VisualOdometry(classical(scale_policy="constant_speed", speed_prior_mps=speed))
        vo.process(frames[0])
        est = vo.process(frames[1])
        assert est.lost == lost, est.message
    assert "at 30.0 m/s is a sharper turn than odometry.max_lateral_accel_mps2=10" in est.message


def _street_step(offset_m) -> list:
    """Two frames 0.1 s apart of the seed-5 street render: the start, and the camera moved by
    ``offset_m`` in its own frame, with no turn."""
    from epigraph_vo.data.frame import Frame
    from epigraph_vo.data.render import StreetSequence
    from epigraph_vo.geometry import make_pose

    seq = StreetSequence(2, seed=5)
    start = seq.poses_scene[0]
    moved = start @ make_pose(np.eye(3), offset_m)
    images = [np.clip(255 * seq.renderer.render(T), 0, 255).astype(np.uint8) for T in (start, moved)]
    return [Frame(0.1 * i, image, seq.K) for i, image in enumerate(images)]


def _second_under_arc_limit(frames, limit):
    """The second frame's estimate under ``odometry.max_arc_deviation_deg = limit`` (None: the
    default), MAGSAC++ solving."""
    vo = VisualOdometry(classical(**({} if limit is None else {"max_arc_deviation_deg": limit})))
    vo.process(frames[0])
    return vo.process(frames[1])


def test_a_step_25_deg_off_the_arc_is_not_believed_under_the_default():
    """A rendered street seen again 1.5 m ahead and 0.7 m to the side, 25 deg off the optical
    axis with no turn. The tuning drives' correct steps stay within 4 deg of their arc, while
    the wrong poses the old 30 deg let through slid up to 27 deg: the default (20) refuses it;
    30 took it."""
    frames = _street_step([0.7, 0.0, 1.5])
    for limit, lost in ((None, True), (30.0, False)):
        est = _second_under_arc_limit(frames, limit)
        assert est.lost == lost, est.message


def test_a_camera_that_moves_sideways_is_off_the_arc_and_not_believed():
    """A rendered street seen again 1.2 m to the side and 0.3 m ahead (76 deg off the optical
    axis, no turn): no car moves so. Under the default ``max_arc_deviation_deg`` the pair is not
    believed and the frame is lost, saying why; with 90 (a hand-held camera) it is tracked, and
    its direction is the true one."""
    from epigraph_vo.geometry.arc import off_axis_deg

    frames = _street_step([1.2, 0.0, 0.3])  # in the camera's own frame: right, ahead
    for limit, lost in ((None, True), (90.0, False)):
        est = _second_under_arc_limit(frames, limit)
        assert est.lost == lost, est.message
        if lost:
            assert f"beyond odometry.max_arc_deviation_deg={config.OdometryConfig().max_arc_deviation_deg:g}" in est.message
    c = est.T_kf_cam[:3, 3]
    assert np.degrees(np.arccos(c @ [1.2, 0.0, 0.3] / np.linalg.norm(c) / np.hypot(1.2, 0.3))) < 3.0
    R = est.T_kf_cam[:3, :3].T  # X_2 = R X_1 + t
    assert off_axis_deg(R, -R @ c) == pytest.approx(np.degrees(np.arctan2(1.2, 0.3)), abs=3.0)


def test_a_car_that_moves_backwards_at_speed_is_not_believed(street):
    """The street played backwards (frame 6, then frame 3): the camera reverses. At a measured
    10 m/s no car does (``max_reverse_mps`` 3), and the pair is not believed; at 1 m/s, or
    where the speed is only the prior (``constant_speed``), it is tracked, backwards."""
    from epigraph_vo.geometry.arc import reverses

    frames = [Frame(0.0, street[6].image, street.K), Frame(0.1, street[3].image, street.K)]
    for policy, speed, lost in (("external", 10.0, True), ("external", 1.0, False), ("constant_speed", None, False)):
        vo = VisualOdometry(classical(scale_policy=policy))
        if speed is not None:
            vo.scale.set_external_speed(speed)
        vo.process(frames[0])
        est = vo.process(frames[1])
        assert est.lost == lost, (policy, speed, est.message)
        if lost:
            assert "moved backwards at 10.0 m/s" in est.message and "max_reverse_mps=3" in est.message
        else:
            R = est.T_kf_cam[:3, :3].T
            assert reverses(R, -R @ est.T_kf_cam[:3, 3]) and est.T_kf_cam[2, 3] < 0


def test_a_frame_whose_pair_is_not_believed_is_the_keyframe_the_next_frame_is_tracked_against():
    """The sideways frame of the test above is lost (its pair is off the arc), but its image is
    good: the odometry restarts on it, so the frame 1 m ahead of it is tracked against it (its
    motion measured, straight ahead), not predicted a second time and made the new keyframe."""
    from epigraph_vo.data.frame import Frame
    from epigraph_vo.data.render import StreetSequence
    from epigraph_vo.geometry import make_pose

    seq = StreetSequence(2, seed=5)
    start = seq.poses_scene[0]
    crab = start @ make_pose(np.eye(3), [1.2, 0.0, 0.3])
    ahead = crab @ make_pose(np.eye(3), [0.0, 0.0, 1.0])
    images = [np.clip(255 * seq.renderer.render(T), 0, 255).astype(np.uint8) for T in (start, crab, ahead)]
    vo = VisualOdometry(classical())
    first, lost, after = (vo.process(Frame(0.1 * i, image, seq.K)) for i, image in enumerate(images))
    assert lost.lost and lost.is_keyframe and "tracking restarts on this frame" in lost.message
    assert lost.covariance[0, 0] >= 1e5 and lost.keyframe_id == lost.frame_id
    assert not after.lost and after.keyframe_id == lost.frame_id, after.message
    c = after.T_kf_cam[:3, 3]
    assert np.degrees(np.arccos(c[2] / np.linalg.norm(c))) < 3.0  # straight ahead, in the lost frame's camera


def test_a_highway_frame_the_plain_match_loses_is_tracked_along_the_predicted_motion():
    """Highway frames 1 s (30 m) apart: the third has 12 inliers with the second, fewer than
    ``min_inliers``. Matched again along the epipolar lines of the motion constant velocity
    predicts, it is tracked, in the true direction; without ``guided_retry`` it is lost."""
    from epigraph_vo.data.render import StreetSequence
    from epigraph_vo.geometry import invert, rotation_angle_deg

    seq = StreetSequence(300, seed=3, route="turns_highway")
    frames = [seq[i] for i in (190, 200, 210)]
    truth = (invert(seq.poses[200]) @ seq.poses[210])[:3, 3]
    for guided in (True, False):
        vo = VisualOdometry(classical(**({} if guided else {"guided_retry": False})))
        *tracked, est = (vo.process(f) for f in frames)
        assert not any(e.lost for e in tracked)
        assert est.lost != guided, est.message
        if guided:
            assert "matched again along the predicted motion's epipolar lines" in est.message
            c = est.T_kf_cam[:3, 3]
            assert np.degrees(np.arccos(c @ truth / np.linalg.norm(c) / np.linalg.norm(truth))) < 2.0


@pytest.mark.parametrize("matcher, how, why, tolerance_deg", [
    ("sift", "matched again along the predicted motion's epipolar lines", "(moved backwards", 3.0),
    ("xfeat", "the predicted motion against the plain matches", "(moved 89 deg off the optical axis", 5.0),
])
def test_a_highway_frame_whose_pose_no_car_makes_is_tracked_from_the_predicted_motion(matcher, how, why,
                                                                                      tolerance_deg):
    """Highway frames 1 s (25 m) apart. On the third, SIFT's plain match keeps 9 inliers and the
    solver's pose on the guided matches moves backwards at 17 m/s, which the reverse gate
    refuses; XFeat has no guided search, and its pose moves 89 deg off the optical axis, which
    the arc gate refuses. Refined from the predicted motion instead (``guided_from_prediction``;
    for XFeat on its plain matches), the frame is tracked, forwards, within 3 (SIFT) and 5
    (XFeat) deg of the true direction; without it the frame is lost."""
    from epigraph_vo.data.render import StreetSequence
    from epigraph_vo.geometry import invert, rotation_angle_deg

    seq = StreetSequence(300, seed=3, route="turns_highway")
    frames = [seq[i] for i in (170, 180, 190)]
    truth = (invert(seq.poses[180]) @ seq.poses[190])[:3, 3]
    for refined in (True, False):
        cfg = config.from_dict({"matcher": {"name": matcher}, "solver": {"method": "magsac"},
                                "odometry": {"guided_from_prediction": refined}})
        vo = VisualOdometry(cfg)
        *tracked, est = (vo.process(f) for f in frames)
        assert not any(e.lost for e in tracked)
        assert est.lost != refined, est.message
        if refined:
            assert est.message.startswith(how)
            assert f"the predicted motion refined on them {why}" in est.message
            c = est.T_kf_cam[:3, 3]
            assert np.degrees(np.arccos(c @ truth / np.linalg.norm(c) / np.linalg.norm(truth))) < tolerance_deg


def test_the_points_two_pairs_share_carry_the_length_from_one_to_the_next():
    """Keyframe A, keyframe B 1.5 m ahead, a frame 2.0 m beyond B: B's landmarks (its inliers
    triangulated with A's baseline in metres) give the pair B -> frame its 2.0 m, noise-free
    exactly and to a few per cent with half a pixel of noise; too few shared points give None."""
    from epigraph_vo.geometry import invert, make_pose, normalize_points, so3_exp
    from epigraph_vo.odometry.landmark_scale import relative_length
    from epigraph_vo.odometry.visual_odometry import _landmarks

    rng = np.random.default_rng(3)
    K = np.array([[700.0, 0, 620], [0, 700.0, 190], [0, 0, 1]])
    X = np.column_stack([rng.uniform(-10, 10, 400), rng.uniform(-3, 1.6, 400), rng.uniform(8, 60, 400)])
    poses = [np.eye(4), make_pose(so3_exp([0, 0.02, 0]), [0.1, 0, 1.5]),
             make_pose(so3_exp([0, 0.05, 0]), [0.2, 0, 3.5])]  # camera in world, z forward

    def pixels(T, noise=0.0):
        Xc = X @ invert(T)[:3, :3].T + invert(T)[:3, 3]
        uv = (Xc / Xc[:, 2:3]) @ K.T
        return uv[:, :2] + rng.normal(0, noise, (len(X), 2)) if noise else uv[:, :2]

    class Estimate:  # the solver's pose of the pair: X_2 = R X_1 + t, |t| = 1
        def __init__(self, Ta, Tb):
            T21 = invert(Tb) @ Ta
            self.R, self.t = T21[:3, :3], T21[:3, 3] / np.linalg.norm(T21[:3, 3])

    for noise, tol in ((0.0, 1e-6), (0.5, 0.05)):
        a, b, f = pixels(poses[0], noise), pixels(poses[1], noise), pixels(poses[2], noise)
        landmarks = _landmarks(a, b, K, K, Estimate(poses[0], poses[1]), np.linalg.norm(poses[1][:3, 3]))
        B = Estimate(poses[1], poses[2])
        x1, x2 = normalize_points(b, K), normalize_points(f, K)
        length, sigma = relative_length(landmarks, b, x1, x2, B.R, B.t)
        assert length == pytest.approx(np.linalg.norm(poses[2][:3, 3] - poses[1][:3, 3]), rel=tol)
        assert 0 <= sigma < 0.2
    assert relative_length(landmarks, b[:5], x1[:5], x2[:5], B.R, B.t) is None
