"""Geometry core: round trips, exact recovery of a known E, and weighted recovery with outliers."""
import numpy as np
import pytest

from epigraph_vo.geometry import (PinholeCamera, canonical_quat, compose, decompose_essential,
                                  eight_point, essential_from_relative_pose, essential_from_Rt,
                                  invert, make_pose, normalize_points, project_to_essential,
                                  quat_to_rot, recover_relative_pose, relative_pose,
                                  rot_to_quat, rotation_angle_deg, sampson_distance, skew,
                                  so3_exp, so3_log)
from epigraph_vo.geometry.epipolar import EpipolarError


def random_rotation(rng, max_angle=np.pi):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return so3_exp(axis * rng.uniform(0, max_angle))


def random_pose(rng, max_angle=np.pi, t_scale=2.0):
    return make_pose(random_rotation(rng, max_angle), rng.normal(size=3) * t_scale)


def two_view_scene(rng, n=200, max_angle=0.3):
    """Points in front of both cameras; returns (T_rel, x1, x2) with normalized homogeneous points."""
    T_rel = make_pose(random_rotation(rng, max_angle), rng.normal(size=3))
    X1 = np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-3, 3, n), rng.uniform(4, 20, n)])
    X2 = (invert(T_rel) @ np.column_stack([X1, np.ones(n)]).T).T[:, :3]
    keep = X2[:, 2] > 0.5
    x1 = X1[keep] / X1[keep, 2:3]
    x2 = X2[keep] / X2[keep, 2:3]
    return T_rel, x1, x2


def same_up_to_scale(A, B):
    A = A / np.linalg.norm(A)
    B = B / np.linalg.norm(B)
    return min(np.abs(A - B).max(), np.abs(A + B).max())


def test_quaternion_round_trip_and_canonical_sign():
    rng = np.random.default_rng(0)
    for _ in range(200):
        R = random_rotation(rng)
        q = rot_to_quat(R)
        assert q[0] >= 0 and np.isclose(np.linalg.norm(q), 1.0)
        np.testing.assert_allclose(quat_to_rot(q), R, atol=1e-12)
        np.testing.assert_allclose(quat_to_rot(-q), R, atol=1e-12)  # q and -q: the same rotation
        np.testing.assert_allclose(canonical_quat(-q), q, atol=1e-12)


def test_quaternion_known_values():
    # 90 degrees about z: q = (cos 45, 0, 0, sin 45); maps x to y.
    q = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    np.testing.assert_allclose(quat_to_rot(q) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    # 180 degrees about x: w = 0, sign fixed by x > 0
    R = np.diag([1.0, -1.0, -1.0])
    np.testing.assert_allclose(rot_to_quat(R), [0, 1, 0, 0], atol=1e-12)


def test_so3_exp_log_and_angle():
    rng = np.random.default_rng(1)
    for _ in range(100):
        w = rng.normal(size=3)
        w *= rng.uniform(0, np.pi - 1e-3) / np.linalg.norm(w)
        np.testing.assert_allclose(so3_log(so3_exp(w)), w, atol=1e-9)
        assert np.isclose(rotation_angle_deg(so3_exp(w)), np.degrees(np.linalg.norm(w)))


def test_se3_invert_compose_relative():
    rng = np.random.default_rng(2)
    A, B = random_pose(rng), random_pose(rng)
    np.testing.assert_allclose(compose(A, invert(A)), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(invert(compose(A, B)), compose(invert(B), invert(A)), atol=1e-12)
    # Chaining per CONVENTIONS.md: T_w_2 = T_w_1 @ T_rel
    np.testing.assert_allclose(A @ relative_pose(A, B), B, atol=1e-12)
    batch = np.stack([A, B])
    np.testing.assert_allclose(invert(batch)[1], invert(B), atol=1e-12)


def test_skew_is_cross_product():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-12)
    np.testing.assert_allclose(skew(a).T, -skew(a))


def test_camera_normalize_and_project_round_trip():
    cam = PinholeCamera(fx=718.856, fy=718.856, cx=607.19, cy=185.22)
    np.testing.assert_allclose(cam.K @ cam.K_inv, np.eye(3), atol=1e-12)
    px = np.array([[0.0, 0.0], [607.19, 185.22], [1240.0, 375.0]])
    x = cam.normalize(px)
    assert x.shape == (3, 3) and np.allclose(x[:, 2], 1.0)
    np.testing.assert_allclose(x[1, :2], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(cam.project(x * 7.0), px, atol=1e-9)
    np.testing.assert_allclose(normalize_points(px, cam.K), (cam.K_inv @ np.column_stack([px, np.ones(3)]).T).T)
    assert PinholeCamera.from_K(cam.K) == cam


def test_epipolar_constraint_and_sampson_zero_on_inliers():
    rng = np.random.default_rng(4)
    T_rel, x1, x2 = two_view_scene(rng)
    E = essential_from_relative_pose(T_rel)
    np.testing.assert_allclose(np.einsum("ij,jk,ik->i", x2, E, x1), 0.0, atol=1e-12)
    assert sampson_distance(E, x1, x2).max() < 1e-20
    # A point displaced by a known amount perpendicular to its epipolar line: for a small
    # offset the Sampson distance is the squared offset (first-order geometric error), within
    # a factor of 2 (the error is shared between the two images).
    line = E @ x1[0]
    n = line[:2] / np.linalg.norm(line[:2])
    x2_off = x2[:1].copy()
    x2_off[0, :2] += 1e-3 * n
    d = sampson_distance(E, x1[:1], x2_off)[0]
    assert 0.25e-6 < d < 1.01e-6


def test_eight_point_recovers_known_E_from_noiseless_points():
    rng = np.random.default_rng(5)
    for _ in range(20):
        T_rel, x1, x2 = two_view_scene(rng)
        E = eight_point(x1, x2)
        assert same_up_to_scale(E, essential_from_relative_pose(T_rel)) < 1e-8
        s = np.linalg.svd(E, compute_uv=False)
        np.testing.assert_allclose(s, [1, 1, 0], atol=1e-9)


def test_decompose_and_cheirality_pick_the_true_pose():
    rng = np.random.default_rng(6)
    T_rel, x1, x2 = two_view_scene(rng)
    E = essential_from_relative_pose(T_rel)
    candidates = decompose_essential(E)
    assert len(candidates) == 4
    R, t, n_front = recover_relative_pose(E, x1, x2)
    T_true = invert(T_rel)
    np.testing.assert_allclose(R, T_true[:3, :3], atol=1e-9)
    np.testing.assert_allclose(t, T_true[:3, 3] / np.linalg.norm(T_true[:3, 3]), atol=1e-9)
    assert n_front == len(x1)
    np.testing.assert_allclose(essential_from_Rt(R, t), E, atol=1e-9)


def test_weighted_eight_point_ignores_zero_weight_outliers():
    rng = np.random.default_rng(7)
    T_rel, x1, x2 = two_view_scene(rng, n=200)
    n = len(x1)
    outliers = rng.permutation(n)[: n // 2]  # 50% outliers
    x2_bad = x2.copy()
    x2_bad[outliers, :2] = rng.uniform(-0.5, 0.5, size=(len(outliers), 2))
    w = np.ones(n)
    w[outliers] = 0.0
    E_true = essential_from_relative_pose(T_rel)
    assert same_up_to_scale(eight_point(x1, x2_bad, weights=w), E_true) < 1e-8
    assert same_up_to_scale(eight_point(x1, x2_bad), E_true) > 1e-2  # unweighted is ruined


def test_project_to_essential_spectrum():
    rng = np.random.default_rng(8)
    s = np.linalg.svd(project_to_essential(rng.normal(size=(3, 3))), compute_uv=False)
    np.testing.assert_allclose(s, [1, 1, 0], atol=1e-12)


def test_eight_point_rejects_too_few_or_bad_weights():
    rng = np.random.default_rng(9)
    _, x1, x2 = two_view_scene(rng, n=50)
    with pytest.raises(EpipolarError):
        eight_point(x1[:7], x2[:7])
    with pytest.raises(EpipolarError):
        eight_point(x1, x2, weights=np.full(len(x1), np.nan))


def test_a_cars_step_lies_on_the_arc_of_its_turn_and_one_yaw_finds_it_among_outliers():
    """``arc_pose``: camera 2 half the turn off the axis, ahead, on the arc; a sideways step is
    off it. ``arc_hypothesis`` finds a 12 deg turn from 60 true matches among 240 uniform ones,
    to the fine grid's step, and its inliers are the true matches."""
    from epigraph_vo.geometry.arc import FINE_STEP_DEG, arc_hypothesis, arc_pose, off_axis_deg, on_arc

    R, t = arc_pose(np.array([12.0, -30.0]))
    assert off_axis_deg(R[0], t[0]) == pytest.approx(6.0) and off_axis_deg(R[1], t[1]) == pytest.approx(15.0)
    from epigraph_vo.geometry import camera2_centre
    c = camera2_centre(R[0], t[0])
    assert c[2] > 0 and c[0] > 0  # ahead, and to the right for a turn to the right
    assert on_arc(R[0], t[0], 1.0) and on_arc(R[0], -t[0], 1.0)  # reversing along it too
    assert not on_arc(np.eye(3), np.array([-1.0, 0.0, -0.3]), 20.0)  # 73 deg sideways, no turn
    rng = np.random.default_rng(3)
    X1 = np.column_stack([rng.uniform(-8, 8, 60), rng.uniform(-2, 1.5, 60), rng.uniform(4, 30, 60)])
    X2 = X1 @ R[0].T + 1.5 * t[0]
    x1 = X1 / X1[:, 2:]
    x2 = X2 / X2[:, 2:]
    x2[:, :2] += rng.normal(size=(60, 2)) * 0.5 / 500
    o1 = np.column_stack([rng.uniform(-0.6, 0.6, (240, 2)), np.ones(240)])
    o2 = np.column_stack([rng.uniform(-0.6, 0.6, (240, 2)), np.ones(240)])
    Ra, ta, inliers = arc_hypothesis(np.vstack([x1, o1]), np.vstack([x2, o2]), 500.0, 2.0, 60.0)
    assert rotation_angle_deg(Ra @ R[0].T) <= FINE_STEP_DEG
    assert inliers[:60].mean() > 0.95 and inliers[60:].mean() < 0.1
