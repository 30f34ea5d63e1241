"""Weighted robust Sampson refinement: its residuals, its convergence on forward motion where the
eight-point solve is biased, its robustness to weighted outliers, and its starts."""
import numpy as np

from epigraph_vo.geometry import (eight_point, invert, make_pose, project_to_essential,
                                  recover_relative_pose, sampson_distance, skew, so3_exp)
from epigraph_vo.geometry.epipolar import sampson_residuals
from epigraph_vo.geometry.refine import refine_relative_pose
from epigraph_vo.evaluation.metrics import dre_deg, dte_deg

FOCAL = 370.0  # KITTI's focal length at 640 px wide


def forward_scene(rng, n=1000, noise_px=0.8, forward=0.6):
    """A car moving ``forward`` m along +z with a slight yaw, street points 4-60 m away.
    Returns (R, t) with X_2 = R X_1 + t (t unit) and the normalized points."""
    T_rel = make_pose(so3_exp([0.0, np.radians(1.0), 0.0]), np.array([0.02, -0.01, forward]))
    X1 = np.column_stack([rng.uniform(-12, 12, n), rng.uniform(-2, 1.6, n), rng.uniform(4, 60, n)])
    T = invert(T_rel)
    X2 = X1 @ T[:3, :3].T + T[:3, 3]
    x1 = X1 / X1[:, 2:3]
    x2 = X2 / X2[:, 2:3]
    x2[:, :2] += rng.normal(size=(n, 2)) * noise_px / FOCAL
    return T[:3, :3], T[:3, 3] / np.linalg.norm(T[:3, 3]), x1, x2


def error_deg(R_gt, t_gt, R, t):
    return max(float(dre_deg(R_gt, R)), float(dte_deg(t_gt, t)))


def test_residuals_are_the_signed_root_of_the_sampson_distance():
    rng = np.random.default_rng(0)
    _, _, x1, x2 = forward_scene(rng, n=50)
    E = rng.normal(size=(3, 3))
    e = sampson_residuals(E, x1, x2)
    np.testing.assert_allclose(e ** 2, sampson_distance(E, x1, x2), rtol=1e-10)
    np.testing.assert_allclose(sampson_residuals(-E, x1, x2), -e)


def test_refinement_reaches_the_optimum_the_eight_point_solve_misses_on_forward_motion():
    """From the eight-point pose and a straight-ahead guess, the refinement ends where it ends
    from the true pose (the optimum under the noise), which the eight-point pose is far from."""
    errors_8pt, errors_refined, gaps = [], [], []
    for seed in range(8):
        rng = np.random.default_rng(seed)
        R_gt, t_gt, x1, x2 = forward_scene(rng, forward=1.0)
        w = np.ones(len(x1))
        R8, t8, _ = recover_relative_pose(project_to_essential(eight_point(x1, x2)), x1, x2)
        R, t = refine_relative_pose([(R8, t8), (np.eye(3), np.array([0.0, 0.0, -1.0]))], x1, x2,
                                    w, scale=1.0 / FOCAL)
        R_opt, t_opt = refine_relative_pose([(R_gt, t_gt)], x1, x2, w, scale=1.0 / FOCAL)
        errors_8pt.append(error_deg(R_gt, t_gt, R8, t8))
        errors_refined.append(error_deg(R_gt, t_gt, R, t))
        gaps.append(error_deg(R_opt, t_opt, R, t))
    assert np.median(gaps) < 0.01 and max(gaps) < 1.5
    assert np.median(errors_refined) < 0.5 * np.median(errors_8pt)


def test_weighted_outliers_barely_pull_the_pose():
    rng = np.random.default_rng(3)
    R_gt, t_gt, x1, x2 = forward_scene(rng, n=600, forward=1.0)
    n_out = 900  # 60 % outliers, weighted as a good classifier would (0.05-0.4)
    o1 = np.column_stack([rng.uniform(-0.8, 0.8, (n_out, 2)), np.ones(n_out)])
    o2 = o1 + np.column_stack([rng.normal(size=(n_out, 2)) * 20 / FOCAL, np.zeros(n_out)])
    X1, X2 = np.vstack([x1, o1]), np.vstack([x2, o2])
    w = np.concatenate([rng.uniform(0.6, 1.0, len(x1)), rng.uniform(0.05, 0.4, n_out)])
    start = (so3_exp([0.0, np.radians(2.0), 0.0]), np.array([0.05, 0.0, -1.0]))
    R, t = refine_relative_pose([start], X1, X2, w, scale=0.5 / FOCAL)
    R_in, t_in = refine_relative_pose([start], x1, x2, np.ones(len(x1)), scale=0.5 / FOCAL)
    assert error_deg(R_gt, t_gt, *start) > 3.0
    # within about half a degree of the inliers alone (0.7 deg here: 0.8 px noise, 1 m baseline)
    assert error_deg(R_gt, t_gt, R, t) < error_deg(R_gt, t_gt, R_in, t_in) + 0.6 < 1.5


def test_the_start_of_lowest_cost_wins_and_too_few_matches_keep_the_first_start():
    rng = np.random.default_rng(5)
    R_gt, t_gt, x1, x2 = forward_scene(rng, n=400, forward=1.0)
    wrong = (so3_exp([0.0, np.radians(40.0), 0.0]), np.array([1.0, 0.0, 0.0]))
    near = (so3_exp([0.0, np.radians(1.5), 0.0]), t_gt + np.array([0.05, 0.0, 0.0]))
    R, t = refine_relative_pose([wrong, near], x1, x2, np.ones(len(x1)), scale=1.0 / FOCAL)
    R_opt, t_opt = refine_relative_pose([(R_gt, t_gt)], x1, x2, np.ones(len(x1)), 1.0 / FOCAL)
    assert error_deg(R_opt, t_opt, R, t) < 0.05
    w = np.zeros(len(x1))
    w[:4] = 1.0
    R, t = refine_relative_pose([wrong, near], x1, x2, w, scale=1.0 / FOCAL)
    np.testing.assert_allclose(R, wrong[0])
    np.testing.assert_allclose(t, wrong[1])


def test_a_refined_pose_lies_on_the_essential_manifold_with_unit_translation():
    rng = np.random.default_rng(9)
    _, _, x1, x2 = forward_scene(rng, n=300)
    R, t = refine_relative_pose([(np.eye(3), np.array([0.0, 0.0, -1.0]))], x1, x2,
                                np.ones(len(x1)), scale=1.0 / FOCAL)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
    assert np.isclose(np.linalg.det(R), 1.0) and np.isclose(np.linalg.norm(t), 1.0)
    s = np.linalg.svd(skew(t) @ R, compute_uv=False)
    np.testing.assert_allclose(s, [1.0, 1.0, 0.0], atol=1e-9)


def test_the_written_out_small_products_are_numpys_to_the_bit():
    """The refinement's 3-vector fast paths (``skew`` of one vector, ``_cross``) keep its poses
    bit for bit what numpy's general routines give: the speed-up changes no estimate."""
    from epigraph_vo.geometry.refine import _cross
    from epigraph_vo.geometry.se3 import skew

    rng = np.random.default_rng(3)
    for a, b in rng.normal(size=(200, 2, 3)) * 10.0 ** rng.integers(-6, 6, size=(200, 2, 1)):
        assert np.array_equal(_cross(a, b), np.cross(a, b))
        assert np.array_equal(skew(a), skew(a[None])[0])
