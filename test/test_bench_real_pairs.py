"""benchmarks/bench_real_pairs.py on simulated pairs saved as a pairs file: the tables per spacing,
the network compared pair by pair with the best classical solver, and a missing file refused in
one line."""
import json

import pytest

from scripts import BENCHMARKS, load_script


@pytest.fixture(scope="module")
def bench():
    return load_script(BENCHMARKS / "bench_real_pairs.py")


def test_every_spacing_and_the_paired_rows(bench, tmp_path, capsys):
    from epigraph_vo import config
    from epigraph_vo.data.pairs import save_pairs
    from epigraph_vo.data.simulator import make_simulator

    sim = make_simulator(config.SimulatorConfig(n_matches=300))
    samples = [sim.pair(4322, i, outlier_ratio=0.3) for i in range(4)]
    for i, s in enumerate(samples):
        s.info["d"] = 1 + 9 * (i % 2)
    save_pairs(tmp_path / "pairs.npz", samples)
    assert bench.main(["--pairs", str(tmp_path / "pairs.npz"), "--models",
                       "magsac,poselib,gcn3gat/nullspace", "--json"]) == 0
    out = capsys.readouterr().out
    result = json.loads(out.strip().splitlines()[-1])
    assert {(r["group"], r["method"]) for r in result["results"]} == {
        (g, m) for g in ("d=1", "d=10") for m in ("magsac", "poselib", "gcn3gat/nullspace")}
    assert [(r["group"], r["method"]) for r in result["paired"]] == [
        ("d=1", "gcn3gat/nullspace"), ("d=10", "gcn3gat/nullspace")]
    assert all(r["pairs"] == 2 and r["reference"] in ("magsac", "poselib") for r in result["paired"])
    assert "Pair by pair against the best classical solver" in out


def test_a_missing_pairs_file_is_one_line(bench, tmp_path, capsys):
    assert bench.main(["--pairs", str(tmp_path / "none.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "none.npz" in err[0]
