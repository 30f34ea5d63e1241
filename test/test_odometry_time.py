"""Time in the odometry core (issue 12): gaps are breaks, stale and duplicate stamps are dropped,
solver exceptions are reported; and the one conversion to nav_msgs/Odometry's numbers."""
import logging
from pathlib import Path

import numpy as np
import pytest

from epigraph_vo import config
from epigraph_vo.data.bag import BagSequence, read_ground_truth
from epigraph_vo.odometry import VisualOdometry
from epigraph_vo.data.odometry_msg import (UNKNOWN_VARIANCE, ExtrinsicError, extrinsic_to_T,
                                             odometry_fields, pose_from_fields)
from epigraph_vo.throttle import ThrottledWarnings

SAMPLE_BAG = Path(__file__).resolve().parents[1] / "bags" / "sample_street"
MAX_STEP_RATIO = 3.0  # issue 12's bound: no published step beyond 3x the true motion


@pytest.fixture(scope="module")
def sample():
    """The first 24 frames of the sample bag and their true camera positions."""
    frames = [f for _, f in zip(range(24), BagSequence(SAMPLE_BAG))]
    gt_stamps, gt_poses = read_ground_truth(SAMPLE_BAG)
    return frames, dict(zip(np.round(gt_stamps, 6), gt_poses[:, :3, 3]))


def classical(**odometry):
    return VisualOdometry(config.from_dict({"solver": {"method": "magsac"}, "odometry": odometry}))


def assert_steps_bounded(estimates, truth, stamps_of_truth):
    """Every step between consecutive estimates is at most 3x the true motion between the images."""
    for a, b, ta, tb in zip(estimates, estimates[1:], stamps_of_truth, stamps_of_truth[1:]):
        step = np.linalg.norm(b.T_odom_cam[:3, 3] - a.T_odom_cam[:3, 3])
        true = np.linalg.norm(truth[round(tb, 6)] - truth[round(ta, 6)])
        assert step <= MAX_STEP_RATIO * true + 1e-6, (b.stamp, step, true)
    assert all(b.stamp > a.stamp for a, b in zip(estimates, estimates[1:]))


def test_a_stamp_gap_is_a_break_not_an_extrapolation(sample):
    frames, truth = sample
    vo = classical(scale_policy="constant_speed", max_gap_s=1.0)  # speed x dt: the 700 m case
    shifted = frames[:10] + [f._replace(stamp=f.stamp + 100.0) for f in frames[10:16]]
    estimates = [vo.process(f) for f in shifted]
    gap = estimates[10]
    assert gap.lost and gap.is_keyframe and "odometry.max_gap_s" in gap.message
    np.testing.assert_allclose(gap.T_odom_cam, estimates[9].T_odom_cam)  # nothing extrapolated
    assert gap.covariance[0, 0] == pytest.approx(1000.0 ** 2)
    assert not any(e.lost for e in estimates[11:])  # tracking resumes at once
    assert_steps_bounded(estimates, truth, [f.stamp for f in frames[:16]])


def test_a_gap_within_the_limit_is_tracked(sample):
    frames, truth = sample
    vo = classical(max_gap_s=1.0)
    skipped = frames[:6] + frames[8:12]  # 0.3 s between two frames: still tracked
    estimates = [vo.process(f) for f in skipped]
    assert not any(e.lost for e in estimates)
    assert_steps_bounded(estimates, truth, [f.stamp for f in skipped])


def test_stale_and_duplicate_stamps_are_dropped_with_one_warning_each(sample, caplog):
    frames, truth = sample
    vo = classical()
    with caplog.at_level(logging.WARNING, logger="epigraph_vo.odometry.visual_odometry"):
        kept = [vo.process(f) for f in frames[:8]]
        assert vo.process(frames[7]._replace(stamp=frames[7].stamp - 2.0)) is None  # 2 s back
        assert vo.process(frames[3]) is None  # an old frame again
        assert vo.process(frames[8]._replace(stamp=frames[7].stamp)) is None  # the last stamp twice
        assert vo.process(frames[8]._replace(stamp=frames[7].stamp)) is None
        kept += [vo.process(f) for f in frames[8:12]]
    warnings = [r.getMessage() for r in caplog.records]
    assert sum("stale frame dropped" in w for w in warnings) == 1  # throttled: once per kind
    assert sum("duplicate frame dropped" in w for w in warnings) == 1
    assert not any(e.lost or e.restarted for e in kept)  # 2 s back, then 1.6 s on: not a stream
    assert_steps_bounded(kept, truth, [f.stamp for f in frames[:12]])


def test_a_looped_stream_starts_a_new_trajectory_where_a_second_frame_confirms_the_jump(sample, caplog):
    """A bag played with --loop: its stamps start again. Dropping every frame as stale until they
    pass the last one would stop the odometry for the length of the bag."""
    frames, truth = sample
    vo = classical(max_gap_s=1.0)
    assert not any(vo.process(f).lost for f in frames[:16])
    with caplog.at_level(logging.WARNING, logger="epigraph_vo.odometry.visual_odometry"):
        assert vo.process(frames[0]) is None  # 1.5 s back: stale until the next frame says otherwise
        again = [vo.process(f) for f in frames[1:10]]
    assert again[0].restarted and again[0].tracked_by == "first frame" and not again[0].lost
    assert "jumped back 1.400 s" in again[0].message
    np.testing.assert_allclose(again[0].T_odom_cam, np.eye(4))  # a new trajectory, at the origin
    assert not any(e.restarted or e.lost for e in again[1:])
    assert_steps_bounded(again, truth, [f.stamp for f in frames[1:10]])
    assert sum("stamps jumped back" in r.getMessage() for r in caplog.records) == 1


def test_a_solver_exception_is_a_warning_with_its_type_once_per_kind(sample, caplog, monkeypatch):
    frames, _ = sample
    vo = classical()

    def broken(*args):
        raise RuntimeError("injected fault")

    monkeypatch.setattr(vo.solver, "_solve", broken)  # a bug inside the solver, not bad geometry
    with caplog.at_level(logging.WARNING):
        estimates = [vo.process(f) for f in frames[:8]]
    lost = [e for e in estimates if e.lost]  # each lost frame re-initializes on the next one
    assert len(lost) >= 3 and all("RuntimeError" in e.message for e in lost)
    reports = [r for r in caplog.records if "RuntimeError" in r.getMessage()]
    assert len(reports) == 1 and reports[0].levelno == logging.WARNING and reports[0].exc_info


def test_throttled_warnings_count_what_they_hold_back(caplog):
    now = [0.0]
    warn = ThrottledWarnings(logging.getLogger("throttle_test"), period_s=5.0, clock=lambda: now[0])
    with caplog.at_level(logging.WARNING, logger="throttle_test"):
        assert warn.warning("a", "first") and warn.warning("b", "other kind")
        assert not warn.warning("a", "again")
        now[0] = 6.0
        assert warn.warning("a", "later")
    assert [r.getMessage() for r in caplog.records] == ["first", "other kind",
                                                        "later (1 more since the last report)"]


def test_odometry_fields_are_the_message_in_its_own_order(sample):
    frames, _ = sample
    vo = classical()
    first, second = vo.process(frames[0]), vo.process(frames[1])
    car = extrinsic_to_T([0, 0, 1.65, 0.5, -0.5, 0.5, -0.5])  # a forward camera on a car
    f0 = odometry_fields(first, None, car)
    assert f0.twist_covariance == tuple((np.eye(6) * UNKNOWN_VARIANCE).reshape(-1))  # unknown, not 0
    assert f0.stamp_ns == 1_600_000_000_000_000_000
    f1 = odometry_fields(second, first.stamp, car)
    T_base = car @ second.T_odom_cam @ np.linalg.inv(car)
    np.testing.assert_allclose(pose_from_fields(f1.pose.position, f1.pose.orientation), T_base, atol=1e-9)
    assert f1.pose.orientation[3] >= 0  # w last (ROS order), sign w >= 0
    assert f1.linear[0] > 5.0 and abs(f1.linear[1]) < 1.0  # base x forward at street speed
    assert np.all(np.diag(np.reshape(f1.twist_covariance, (6, 6))) > 0)


@pytest.mark.parametrize("bad", [[1.0, 2.0], [0, 0, 0, 0, 0, 0, 0], [0, 0, 0, float("nan"), 0, 0, 1], "x"])
def test_a_bad_extrinsic_is_a_user_error(bad):
    with pytest.raises(ExtrinsicError, match="ros.base_to_camera"):
        extrinsic_to_T(bad)


def test_warm_up_changes_no_estimate(sample):
    frames, _ = sample
    cold, warm = classical(), classical()
    warm.warm_up()
    for f in frames[:5]:
        a, b = cold.process(f), warm.process(f)
        np.testing.assert_array_equal(a.T_odom_cam, b.T_odom_cam)
        assert a.is_keyframe == b.is_keyframe and a.n_inliers == b.n_inliers


def test_replay_refuses_two_streams_in_one_input_and_writes_nothing(sample, tmp_path):
    """The node starts a new trajectory where the stamps jump back; replay evaluates one stream
    against one ground truth, so it names the frame and stops before writing anything."""
    from epigraph_vo.apps.pipeline import OdometryPipeline, PipelineError

    frames, _ = sample
    cfg = config.from_dict({"solver": {"method": "magsac"}})
    pipeline = OdometryPipeline(frames[:14] + frames[:4], cfg, tmp_path / "run", progress=False)
    with pytest.raises(PipelineError, match=r"frame 14 \(t=.*\): the stamps jumped back .*split it$"):
        pipeline.run()
    assert list(tmp_path.iterdir()) == []
