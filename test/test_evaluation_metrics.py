"""Evaluation metrics against evo (the oracle), the KITTI metric by hand, and Sim(3) round trips."""
import copy

import numpy as np
import pytest
from evo.core import metrics as evo_metrics
from evo.core.trajectory import PosePath3D

from epigraph_vo.evaluation import (ALIGN_MODES, AlignmentError, EvaluationError, align_trajectory,
                                    ape, apply_sim3, ate_rmse, dre_deg, dte_deg, evaluate,
                                    kitti_odometry_error, pair_errors, pose_auc, rpe, umeyama)
from epigraph_vo.geometry import make_pose, so3_exp

EVO_ALIGN = {"none": None, "se3": {}, "sim3": {"correct_scale": True},
             "scale": {"correct_only_scale": True}}


def random_trajectory(rng, n=60):
    """A random walk of ``n`` T_w_c poses: small rotations, metre-sized steps."""
    poses = [make_pose(so3_exp(rng.normal(size=3)), rng.normal(size=3))]
    for _ in range(n - 1):
        poses.append(poses[-1] @ make_pose(so3_exp(rng.normal(0, 0.1, 3)), rng.normal(0, 1, 3)))
    return np.stack(poses)


def random_sim3(rng):
    return rng.uniform(0.2, 5.0), so3_exp(rng.normal(size=3)), rng.normal(0, 10, 3)


def noisy_estimate(rng, gt):
    """A perturbed copy of ``gt`` in another (similarity) frame, as monocular VO would give."""
    noisy = np.stack([T @ make_pose(so3_exp(rng.normal(0, 0.05, 3)), rng.normal(0, 0.3, 3))
                      for T in gt])
    return apply_sim3(noisy, *random_sim3(rng))


def evo_aligned(gt, est, mode):
    ref, path = PosePath3D(poses_se3=list(gt)), PosePath3D(poses_se3=list(copy.deepcopy(est)))
    if EVO_ALIGN[mode] is not None:
        path.align(ref, **EVO_ALIGN[mode])
    return ref, path


def evo_errors(metric, ref, path):
    metric.process_data((ref, path))
    return metric.error


@pytest.mark.parametrize("mode", ALIGN_MODES)
def test_ape_ate_rpe_equal_evo_for_each_alignment(mode):
    rng = np.random.default_rng(ALIGN_MODES.index(mode))
    gt = random_trajectory(rng)
    est = noisy_estimate(rng, gt)
    ref, path = evo_aligned(gt, est, mode)
    aligned = align_trajectory(est, gt, mode)
    np.testing.assert_allclose(aligned, np.stack(path.poses_se3), atol=1e-6)

    R = evo_metrics.PoseRelation
    ape_t, ape_r = ape(gt, aligned)
    rpe_t, rpe_r = rpe(gt, aligned)
    for ours, evo_metric in ((ape_t, evo_metrics.APE(R.translation_part)),
                             (ape_r, evo_metrics.APE(R.rotation_angle_deg)),
                             (rpe_t, evo_metrics.RPE(R.translation_part)),
                             (rpe_r, evo_metrics.RPE(R.rotation_angle_deg))):
        np.testing.assert_allclose(ours, evo_errors(evo_metric, ref, path), atol=1e-6)

    ape_metric = evo_metrics.APE(R.translation_part)
    ape_metric.process_data((ref, path))
    evo_ate = ape_metric.get_statistic(evo_metrics.StatisticsType.rmse)
    assert ate_rmse(gt, aligned) == pytest.approx(evo_ate, abs=1e-6)
    summary = evaluate(gt, est, mode).to_dict()
    assert summary["ate_rmse"] == pytest.approx(evo_ate, abs=1e-6)
    assert summary["ape_r_mean"] == pytest.approx(np.mean(ape_r), abs=1e-9)


def test_sim3_transformed_copy_aligns_back_to_zero_error():
    rng = np.random.default_rng(7)
    gt = random_trajectory(rng)
    s, R, t = random_sim3(rng)
    moved = apply_sim3(gt, s, R, t)
    d = evaluate(gt, moved, "sim3").to_dict()
    for key in ("ate_rmse", "ape_t_mean", "ape_r_mean", "rpe_t_rmse", "rpe_r_rmse", "dre_mean"):
        assert d[key] == pytest.approx(0.0, abs=1e-6), key
    # Umeyama returns the inverse similarity: gt = s' R' moved + t'
    s_back, R_back, t_back = umeyama(moved[:, :3, 3], gt[:, :3, 3], with_scale=True)
    assert s_back == pytest.approx(1.0 / s)
    np.testing.assert_allclose(R_back, R.T, atol=1e-9)
    np.testing.assert_allclose(t_back, -R.T @ t / s, atol=1e-9)


def test_se3_alignment_keeps_the_scale_error():
    rng = np.random.default_rng(3)
    gt = random_trajectory(rng)
    doubled = apply_sim3(gt, 2.0, np.eye(3), np.zeros(3))
    assert evaluate(gt, doubled, "se3").to_dict()["ate_rmse"] > 1.0
    assert evaluate(gt, doubled, "scale").to_dict()["ate_rmse"] == pytest.approx(0.0, abs=1e-9)


def test_scale_ratio_is_the_raw_path_length_over_the_true_one_under_every_alignment():
    rng = np.random.default_rng(5)
    gt = random_trajectory(rng)
    short = apply_sim3(gt, 0.7, *random_sim3(rng)[1:])
    for mode in ALIGN_MODES:
        assert evaluate(gt, short, mode).to_dict()["scale_ratio"] == pytest.approx(0.7, rel=1e-9), mode
    assert evaluate(gt, short, "sim3").to_dict()["ate_rmse"] == pytest.approx(0.0, abs=1e-6)
    still = np.repeat(gt[:1], 5, axis=0)
    assert evaluate(still, still, "none").to_dict()["scale_ratio"] is None


def test_collinear_positions_cannot_be_aligned():
    line = np.stack([make_pose(np.eye(3), [0.0, 0.0, float(i)]) for i in range(10)])
    with pytest.raises(AlignmentError, match="degenerate"):
        align_trajectory(line, line, "se3")
    assert evaluate(line, line, "none").to_dict()["ate_rmse"] == 0.0


def test_evaluate_rejects_unequal_or_single_pose_input():
    gt = random_trajectory(np.random.default_rng(0), n=5)
    with pytest.raises(EvaluationError, match="5 ground-truth poses but 4"):
        evaluate(gt, gt[:4], "none")
    with pytest.raises(EvaluationError, match="at least 2 poses"):
        evaluate(gt[:1], gt[:1], "none")


def straight_line(n, step_m=1.0):
    """Camera driving forward (+z) in a straight line, ``step_m`` per frame."""
    return np.stack([make_pose(np.eye(3), [0.0, 0.0, step_m * i]) for i in range(n)])


def test_kitti_metric_by_hand_translation():
    # 121 frames, 1 m apart: only 100 m segments exist, from frames 0 and 10; the devkit ends a
    # segment at the first frame *beyond* 100 m, i.e. 101 m later. A 1% long estimate is then
    # 1.01 m off over each 100 m: t_rel = 1.01 %, no rotation error.
    gt = straight_line(121)
    est = apply_sim3(gt, 1.01, np.eye(3), np.zeros(3))
    err = kitti_odometry_error(gt, est)
    assert err.n_segments == 2
    assert err.t_rel == pytest.approx(1.01)
    assert err.r_rel == pytest.approx(0.0, abs=1e-9)


def test_kitti_metric_by_hand_rotation():
    # The estimate yaws 0.001 rad per frame: over the 101 frames of a 100 m segment it is off by
    # 0.101 rad; the devkit divides by the segment length: 0.101 rad / 100 m = 5.787 deg / 100 m.
    gt = straight_line(121)
    est = gt.copy()
    est[:, :3, :3] = np.stack([so3_exp([0.0, 0.001 * i, 0.0]) for i in range(121)])
    assert kitti_odometry_error(gt, est).r_rel == pytest.approx(np.degrees(0.101), rel=1e-6)


def test_kitti_metric_undefined_under_100_m():
    gt = straight_line(50)
    err = kitti_odometry_error(gt, gt)
    assert err.n_segments == 0 and np.isnan(err.t_rel)
    d = evaluate(gt, gt, "none").to_dict()
    assert d["kitti_t_rel"] is None and d["kitti_r_rel"] is None
    assert d["length_m"] == pytest.approx(49.0) and d["n_poses"] == 50


def test_dre_dte_conventions_and_broadcasting():
    R = np.stack([so3_exp([0.0, np.radians(a), 0.0]) for a in (0.0, 10.0, 90.0)])
    np.testing.assert_allclose(dre_deg(np.eye(3), R), [0.0, 10.0, 90.0], atol=1e-6)
    np.testing.assert_allclose(dre_deg(R, R), 0.0, atol=1e-6)
    t = np.array([[1.0, 0, 0], [0, 1.0, 0], [-2.0, 0, 0]])
    np.testing.assert_allclose(dte_deg(np.array([3.0, 0, 0]), t), [0.0, 90.0, 180.0], atol=1e-6)
    assert dte_deg(t[None].repeat(2, axis=0), t).shape == (2, 3)
    assert np.isnan(dte_deg([0.0, 0, 0], [1.0, 0, 0]))


def test_pair_errors_see_one_bad_step():
    gt = straight_line(5)
    est = gt.copy()
    est[3:, :3, 3] += [1.0, 0.0, 0.0]  # step 2 -> 3 goes 45 deg sideways
    dre, dte = pair_errors(gt, est)
    np.testing.assert_allclose(dre, 0.0, atol=1e-6)
    np.testing.assert_allclose(dte, [0.0, 0.0, 45.0, 0.0], atol=1e-6)


def test_pose_auc_by_hand():
    # Recall is 0.5 from 0 deg (one exact pair) and 1.0 from 10 deg on.
    np.testing.assert_allclose(pose_auc([0.0, 10.0]), [0.5, 0.5, 0.875])
    np.testing.assert_allclose(pose_auc([0.0, np.nan], thresholds=(5,)), [0.5])
    np.testing.assert_allclose(pose_auc(np.zeros(4)), [1.0, 1.0, 1.0])
