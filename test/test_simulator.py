"""The correspondence simulator: ground truth consistent with the matches, outliers as asked,
informative confidence, determinism, and both motion modes."""
import dataclasses

import numpy as np
import pytest

from epigraph_vo.config import SimulatorConfig
from epigraph_vo.data.pairs import gt_inliers, sampson_errors
from epigraph_vo.data.simulator import (KITTI_INTRINSICS, SimulatorError, kitti_intrinsics,
                                        make_simulator)
from epigraph_vo.geometry import normalize_points, quat_to_rot

TAU = 1e-4


def _sim(**kw):
    return make_simulator(dataclasses.replace(SimulatorConfig(n_matches=500), **kw))


def _algebraic(sample):
    x1 = normalize_points(sample.kpts0, sample.K0)
    x2 = normalize_points(sample.kpts1, sample.K1)
    return np.abs(np.einsum("ij,jk,ik->i", x2, sample.E, x1))


@pytest.mark.parametrize("mode", ["kitti", "general"])
def test_noise_free_inliers_satisfy_the_epipolar_constraint(mode):
    sim = _sim(mode=mode, pixel_noise_px=[0.0, 0.0], spacings=[1, 10])
    for sample in sim.pairs(5, seed=3):
        inl = sample.inlier
        assert inl.sum() > 0
        assert np.max(_algebraic(sample)[inl]) < 1e-5  # float32 pixels limit this, not the model
        assert np.max(sampson_errors(sample)[inl]) < 1e-9


def test_noisy_inliers_are_within_tau_and_outliers_mostly_not():
    samples = _sim(outlier_min=0.5, outlier_max=0.5).pairs(10, seed=4)
    inl = np.concatenate([s.inlier for s in samples])
    labels = np.concatenate([gt_inliers(s, TAU) for s in samples])
    assert labels[inl].mean() > 0.99  # 1 px noise is about a quarter of tau at KITTI's focal length
    assert labels[~inl].mean() < 0.35  # some wrong matches fall on their epipolar line by chance


@pytest.mark.parametrize("ratio", [0.0, 0.3, 0.9])
def test_outlier_ratio_is_honoured(ratio):
    for sample in _sim().pairs(3, seed=5, outlier_ratio=ratio):
        assert len(sample) == 500
        assert abs((~sample.inlier).mean() - ratio) <= 1 / 500
        assert sum(sample.info["outlier_kinds"].values()) == (~sample.inlier).sum()


def test_all_three_outlier_kinds_appear_and_stay_in_the_image():
    sample = _sim().pair(seed=6, index=0, outlier_ratio=0.8)
    kinds = sample.info["outlier_kinds"]
    assert all(kinds[k] > 30 for k in ("uniform", "near_miss", "repeated"))
    w, h = 640, 192
    for kp in (sample.kpts0, sample.kpts1):  # noise may push a point a few px past the border
        assert kp.min() > -5 and kp[:, 0].max() < w + 5 and kp[:, 1].max() < h + 5


def test_confidence_correlates_with_correctness_but_overlaps():
    sample = _sim(n_matches=2000).pair(seed=7, index=0, outlier_ratio=0.5)
    c_in, c_out = sample.conf[sample.inlier], sample.conf[~sample.inlier]
    assert c_in.mean() - c_out.mean() > 0.2
    assert np.corrcoef(sample.conf, sample.inlier.astype(float))[0, 1] > 0.4
    assert (c_out > 0.5).mean() > 0.05 and (c_in < 0.5).mean() > 0.05  # overlapping: no free label
    assert 0.0 <= sample.conf.min() and sample.conf.max() <= 1.0


def test_same_seed_same_pair_and_random_access():
    a, b = _sim(mode="mixed").pairs(4, seed=11), _sim(mode="mixed").pairs(4, seed=11)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.kpts0, y.kpts0)
        np.testing.assert_array_equal(x.kpts1, y.kpts1)
        np.testing.assert_array_equal(x.T_rel, y.T_rel)
    np.testing.assert_array_equal(_sim(mode="mixed").pair(11, 2).kpts1, a[2].kpts1)
    assert not np.array_equal(_sim(mode="mixed").pair(12, 0).kpts0, a[0].kpts0)


def test_kitti_motion_is_forward_driving_and_spacing_scales_it():
    sim = _sim(mode="kitti", forward_m=[1.0, 1.0], turn_prob=0.0)
    for d in (1, 10):
        for sample in sim.pairs(5, seed=8, spacing=d):
            c = sample.T_rel[:3, 3]  # camera 2's centre in camera 1: ahead along +z
            assert c[2] > 0.9 * d and abs(c[1]) < 0.2 * np.sqrt(d)
            assert abs(sample.scale - d) < 0.1 * d
            assert sample.info["spacing"] == d
            angle = np.degrees(2 * np.arccos(np.clip(sample.q[0], -1, 1)))
            assert angle < 5.0


def test_street_depths_span_near_road_and_far_points():
    sample = _sim(outlier_max=0.0, n_matches=2000).pair(seed=9, index=0)
    x1 = normalize_points(sample.kpts0, sample.K0)
    x2 = normalize_points(sample.kpts1, sample.K1)
    from epigraph_vo.geometry.epipolar import triangulate_depths
    z1, _ = triangulate_depths(sample.R, sample.t, x1, x2)
    assert np.percentile(z1, 5) < 12 and np.percentile(z1, 95) > 30
    below = sample.kpts0[:, 1] > sample.K0[1, 2] + 20  # lower image: the road
    assert np.median(z1[below]) < np.median(z1[~below])


def test_general_mode_has_free_rotations_and_translation_directions():
    samples = _sim(mode="general", n_matches=200).pairs(40, seed=10)
    t_dirs = np.array([s.T_rel[:3, 3] / s.scale for s in samples])
    assert (t_dirs[:, 2] < 0).any() and (np.abs(t_dirs[:, 0]) > 0.7).any()  # not just forward
    axes = np.array([s.q[1:] / np.linalg.norm(s.q[1:]) for s in samples])
    assert np.abs(axes).max(0).min() > 0.7  # every axis direction occurs
    for s in samples[:3]:
        np.testing.assert_allclose(quat_to_rot(s.q), s.R, atol=1e-9)
        assert np.allclose(s.E, np.cross(s.t_dir, s.R.T).T)  # [t]x R column by column


def test_default_intrinsics_are_kittis_scaled():
    K = kitti_intrinsics(1241, 376)
    np.testing.assert_allclose(K[[0, 1, 0, 1], [0, 1, 2, 2]], KITTI_INTRINSICS)
    K = _sim().K
    assert 360 < K[0, 0] < 380 and 300 < K[0, 2] < 320


def test_bad_settings_are_one_line_errors():
    with pytest.raises(SimulatorError, match="mode"):
        _sim(mode="underwater")
    with pytest.raises(SimulatorError, match="outlier ratio"):
        _sim(outlier_min=0.5, outlier_max=0.2)
    with pytest.raises(SimulatorError, match=r"sim.near_miss_px: expected 2 numbers"):
        _sim(near_miss_px=[5.0])
    with pytest.raises(SimulatorError, match=r"sim.depth_m: range \[80.0, 3.0\] is reversed"):
        _sim(depth_m=[80.0, 3.0])
    with pytest.raises(SimulatorError, match="sim.spacings"):
        _sim(spacings=[0])
    with pytest.raises(SimulatorError, match="outlier ratio 1.0"):
        _sim().pair(0, 0, outlier_ratio=1.0)
    with pytest.raises(SimulatorError, match="no simulator setting 'aerial'"):
        _sim().pair(0, 0, setting="aerial")


def test_outlier_ratio_changes_only_the_outliers():
    sim = _sim()
    clean, noisy = sim.pair(13, 0, outlier_ratio=0.0), sim.pair(13, 0, outlier_ratio=0.6)
    np.testing.assert_array_equal(clean.T_rel, noisy.T_rel)  # same motion and scene
    assert (~noisy.inlier).sum() == 300
