"""benchmarks/bench_inlier_weights.py: its ROC AUC and precision/recall, a run on simulated pairs
saved as a pairs file, and a missing file refused in one line."""
import numpy as np
import pytest

from scripts import BENCHMARKS, load_script


@pytest.fixture(scope="module")
def bench():
    return load_script(BENCHMARKS / "bench_inlier_weights.py")


def test_roc_auc_and_precision_recall(bench):
    labels = np.array([True, True, False, False])
    assert bench.roc_auc(np.array([0.9, 0.8, 0.2, 0.1]), labels) == 1.0
    assert bench.roc_auc(np.array([0.1, 0.2, 0.8, 0.9]), labels) == 0.0
    assert bench.roc_auc(np.full(4, 0.5), labels) == 0.5  # ties count half
    assert bench.roc_auc(np.array([0.9, 0.1, 0.8, 0.2]), labels) == 0.5
    assert np.isnan(bench.roc_auc(np.ones(3), np.ones(3, bool)))
    p, r = bench.precision_recall(np.array([True, True, True, False]), labels)
    assert (p, r) == (pytest.approx(2 / 3), 1.0)
    assert np.isnan(bench.precision_recall(np.zeros(4, bool), labels)[0])


def test_the_weights_on_simulated_pairs_rank_their_inliers(bench, tmp_path, capsys):
    from epigraph_vo import config
    from epigraph_vo.data.pairs import save_pairs
    from epigraph_vo.data.simulator import make_simulator

    sim = make_simulator(config.SimulatorConfig(n_matches=300))
    samples = [sim.pair(4321, i, outlier_ratio=0.4) for i in range(4)]
    for i, s in enumerate(samples):
        s.info["d"] = 1 + 4 * (i % 2)  # two spacings
    save_pairs(tmp_path / "pairs.npz", samples)
    assert bench.main(["--pairs", str(tmp_path / "pairs.npz"), "--json"]) == 0
    out = capsys.readouterr().out
    import json
    rows = json.loads(out.strip().splitlines()[-1])["results"]
    assert [r["d"] for r in rows] == [1, 5] and all(r["pairs"] == 2 for r in rows)
    for r in rows:
        assert 0.3 < r["inlier_share"] < 0.8
        assert r["roc_auc"] > 0.9 and r["trusted_precision"] > 0.9 and r["poselib_precision"] > 0.9
    assert "| d=1 | 2 |" in out


def test_a_missing_pairs_file_is_one_line(bench, tmp_path, capsys):
    assert bench.main(["--pairs", str(tmp_path / "none.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "none.npz" in err[0]
