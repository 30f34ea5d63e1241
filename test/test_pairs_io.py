"""PairSample's ground-truth properties and its npz files (single file and shard folders)."""
import numpy as np
import pytest

from epigraph_vo.config import SimulatorConfig
from epigraph_vo.data.pairs import (PairSample, PairsFileError, gt_inliers, load_pairs,
                                    save_pairs)
from epigraph_vo.data.simulator import make_simulator
from epigraph_vo.geometry import invert, make_pose, quat_to_rot, so3_exp


def _samples(n=3):
    sim = make_simulator(SimulatorConfig(n_matches=120))
    return sim.pairs(n, seed=21)


def _assert_same(a: PairSample, b: PairSample):
    for name in ("kpts0", "kpts1", "conf", "K0", "K1", "T_rel"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    if a.inlier is None:
        assert b.inlier is None
    else:
        np.testing.assert_array_equal(a.inlier, b.inlier)
    assert a.info == b.info


def test_properties_follow_the_conventions():
    R_c = so3_exp([0.02, -0.3, 0.01])  # camera 2's orientation in camera 1
    T_rel = make_pose(R_c, [0.5, 0.1, 2.0])
    s = PairSample(np.zeros((4, 2)), np.zeros((4, 2)), np.ones(4), np.eye(3), np.eye(3), T_rel)
    R, t = invert(T_rel)[:3, :3], invert(T_rel)[:3, 3]
    np.testing.assert_allclose(s.R, R)
    np.testing.assert_allclose(s.t, t)
    assert s.scale == pytest.approx(np.linalg.norm([0.5, 0.1, 2.0]))
    assert np.linalg.norm(s.t_dir) == pytest.approx(1.0)
    assert s.q[0] >= 0 and np.allclose(quat_to_rot(s.q), R)
    X1 = np.array([1.0, -0.5, 6.0])
    X2 = R @ X1 + t
    x1, x2 = X1 / X1[2], X2 / X2[2]
    assert abs(x2 @ s.E @ x1) < 1e-12
    assert len(s.matches) == 4


def test_single_file_round_trip(tmp_path):
    samples = _samples()
    samples.append(PairSample(samples[0].kpts0, samples[0].kpts1, samples[0].conf,
                              samples[0].K0, 2 * samples[0].K1, samples[0].T_rel, None,
                              {"sequence": "00", "frame": 4}))
    path = tmp_path / "pairs.npz"
    save_pairs(path, samples)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pairs.npz"]  # no temporary left
    loaded = load_pairs(path)
    assert len(loaded) == len(samples)
    for a, b in zip(samples, loaded):
        _assert_same(a, b)


def test_shard_folder_round_trip(tmp_path):
    samples = _samples(5)
    save_pairs(tmp_path / "shards", samples, shard_size=2)
    assert sorted(p.name for p in (tmp_path / "shards").iterdir()) == [
        "pairs_00000.npz", "pairs_00001.npz", "pairs_00002.npz"]
    for a, b in zip(samples, load_pairs(tmp_path / "shards")):
        _assert_same(a, b)


def test_empty_list_round_trips(tmp_path):
    save_pairs(tmp_path / "none.npz", [])
    assert load_pairs(tmp_path / "none.npz") == []


def test_gt_inliers_agree_with_the_simulators_mask():
    sim = make_simulator(SimulatorConfig(n_matches=400))
    sample = sim.pair(seed=22, index=0, outlier_ratio=0.5)
    labels = gt_inliers(sample, tau=1e-4)
    assert labels[sample.inlier].mean() > 0.98
    # a near miss along its epipolar line is geometrically an inlier: about 1 in 6 wrong matches
    assert labels[~sample.inlier].mean() < 0.35


def test_bad_files_are_one_line_errors(tmp_path):
    with pytest.raises(PairsFileError, match="no such pairs file"):
        load_pairs(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(PairsFileError, match="other.npz: not a pairs file"):
        load_pairs(tmp_path / "other.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(PairsFileError, match="junk.npz: cannot read"):
        load_pairs(tmp_path / "junk.npz")
    (tmp_path / "empty").mkdir()
    with pytest.raises(PairsFileError, match="no .npz shards"):
        load_pairs(tmp_path / "empty")
