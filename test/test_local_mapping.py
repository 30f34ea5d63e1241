"""Local mapping in the odometry loop: BA refinements reach the chain and lower the drift."""
import numpy as np
import pytest

from epigraph_vo import config
from epigraph_vo.evaluation import evaluate
from epigraph_vo.geometry import make_pose, so3_exp
from epigraph_vo.odometry import VisualOdometry
from epigraph_vo.odometry.keyframes import Keyframe, KeyframeBuffer
from epigraph_vo.odometry.local_mapping import LocalMapper, apply_refinement


def test_apply_refinement_moves_newer_keyframes_by_the_newest_correction():
    buf = KeyframeBuffer(5)
    for i in range(4):
        T = make_pose(np.eye(3), [0, 0, i])
        buf.add(Keyframe(i, float(i), np.zeros((2, 2), np.uint8), np.eye(3), T, np.eye(6)))
    C = make_pose(so3_exp([0, 0.01, 0]), [0.1, 0, 0])
    refined = {1: C @ list(buf)[1].T_odom_cam, 2: C @ list(buf)[2].T_odom_cam}
    expected3 = C @ list(buf)[3].T_odom_cam
    correction = apply_refinement(buf, refined)
    np.testing.assert_allclose(correction, C, atol=1e-12)
    frames = list(buf)
    np.testing.assert_allclose(frames[0].T_odom_cam, make_pose(np.eye(3), [0, 0, 0]))  # older: untouched
    np.testing.assert_allclose(frames[2].T_odom_cam, refined[2])
    np.testing.assert_allclose(frames[3].T_odom_cam, expected3, atol=1e-12)
    assert apply_refinement(buf, {}) is None and apply_refinement(buf, {99: np.eye(4)}) is None


@pytest.fixture(scope="module")
def street(tmp_path_factory):
    from epigraph_vo import cli
    from epigraph_vo.data.kitti import KittiSequence

    root = tmp_path_factory.mktemp("street_ba")
    assert cli.main(["render", "--out", str(root), "--frames", "30", "--seed", "8"]) == 0
    return KittiSequence(root / "sequences" / "00")


@pytest.mark.parametrize("asynchronous", [False, True])
def test_ba_in_the_loop_refines_keyframes_and_never_breaks_tracking(street, asynchronous):
    cfg = config.from_dict({"solver.method": "magsac", "ba.enabled": True, "ba.window": 6})
    mapper = LocalMapper(cfg.ba, asynchronous=asynchronous)
    vo = VisualOdometry(cfg, mapper=mapper, record_keyframes=True)
    try:
        estimates = [vo.process(street[i]) for i in range(len(street))]
    finally:
        mapper.close()
    assert not any(e.lost for e in estimates)
    timing = mapper.timing()["ba"]
    assert len(timing["window_ms"]) >= 3 and all(t > 0 for t in timing["window_ms"])
    assert len(timing["residual_ms"]) == len(timing["jacobian_ms"]) == len(timing["window_ms"])
    poses = np.stack([vo.keyframe_poses[e.keyframe_id] @ e.T_kf_cam for e in estimates])
    m = evaluate(street.poses, poses, "sim3").to_dict()
    assert m["ate_rmse"] < 0.05 * m["length_m"]
