"""`epigraph-vo cache-pairs` on a small rendered KITTI-format sequence: real SIFT matches stored
with ground truth that agrees with them."""
import pytest

from epigraph_vo.cli import main
from epigraph_vo.data.pairs import gt_inliers, load_pairs


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    root = tmp_path_factory.mktemp("kitti")
    assert main(["render", "--out", str(root), "--frames", "6", "--seed", "3"]) == 0
    return root / "sequences" / "00"


def test_cache_pairs_stores_matches_with_consistent_ground_truth(sequence, tmp_path):
    out = tmp_path / "pairs.npz"
    assert main(["cache-pairs", "--sequence", str(sequence), "--spacing", "0.1,0.3",
                 "--out", str(out)]) == 0
    samples = load_pairs(out)
    # frames 0..5 at 10 Hz: d = 1 gives 5 pairs, d = 3 gives 3
    assert sorted((s.info["i"], s.info["j"]) for s in samples) == sorted(
        [(i, i + 1) for i in range(5)] + [(i, i + 3) for i in range(3)])
    for s in samples:
        assert s.inlier is None and s.info["matcher"] == "sift"
        assert len(s) >= 50
        assert 0.7 * s.info["d"] < s.scale < 1.5 * s.info["d"]  # about 1 m per frame
        # the stored pose explains most SIFT matches: conventions agree end to end
        assert gt_inliers(s, 1e-4).mean() > 0.6
    assert not list(tmp_path.glob(".*"))  # no temporary left behind


def test_cache_pairs_shards_and_stride(sequence, tmp_path):
    out = tmp_path / "shards"
    assert main(["cache-pairs", "--sequence", str(sequence), "--spacing", "0.1", "--stride", "2",
                 "--shard-size", "2", "--out", str(out)]) == 0
    assert len(list(out.glob("*.npz"))) == 2
    assert [s.info["i"] for s in load_pairs(out)] == [0, 2, 4]


def test_cache_pairs_bad_input_is_one_line(sequence, tmp_path, capsys):
    assert main(["cache-pairs", "--sequence", str(tmp_path / "nope"), "--out",
                 str(tmp_path / "x.npz")]) == 2
    assert "nope: no such sequence folder" in capsys.readouterr().err
    assert main(["cache-pairs", "--sequence", str(sequence), "--spacing", "fast", "--out",
                 str(tmp_path / "x.npz")]) == 2
    assert "--spacing" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()
