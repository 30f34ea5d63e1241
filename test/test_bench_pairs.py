"""`epigraph-vo bench-pairs` on a tiny run, and the benchmark's scoring of failures."""
import json

import numpy as np
import pytest

from epigraph_vo.cli import main
from epigraph_vo.config import Config
from epigraph_vo.apps.pair_benchmark import (BenchmarkError, PairErrors, select_solvers,
                                                   summarize)

KEYS = {"group", "method", "pairs", "median_dre_deg", "median_dte_deg", "median_max_deg",
        "success_rate", "failures", "ms_per_pair", "cpu_ms_per_pair", "auc5", "auc10", "auc20"}


def test_tiny_run_prints_a_table_and_json(capsys):
    assert main(["bench-pairs", "--pairs", "3", "--outliers", "0,0.3", "--models",
                 "ransac,magsac,poselib", "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[0].startswith("| outliers | method | median DRE (deg) | median DTE (deg) |")
    assert len([line for line in out if line.startswith("| 0")]) == 6  # 2 ratios x 3 solvers
    result = json.loads(out[-1])
    assert result["seed"] >= 1000 and result["pairs"] == 3 and result["outliers"] == [0.0, 0.3]
    rows = {(r["group"], r["method"]): r for r in result["results"]}
    assert set(rows) == {(g, m) for g in ("0", "0.3") for m in ("ransac", "magsac", "poselib")}
    for r in rows.values():
        assert set(r) == KEYS and r["pairs"] == 3 and r["ms_per_pair"] > 0
        assert 0.0 <= r["auc5"] <= r["auc10"] <= r["auc20"] <= 1.0
    for method in ("ransac", "magsac", "poselib"):  # clean matches: the classical solvers get it right
        assert rows[("0", method)]["median_max_deg"] < 5.0
        assert rows[("0", method)]["failures"] == 0
    assert rows[("0", "magsac")]["success_rate"] == 1.0


def test_same_seed_same_pairs_for_every_solver_and_run(capsys):
    args = ["bench-pairs", "--pairs", "2", "--outliers", "0.2", "--models", "magsac", "--json"]
    assert main(args) == 0
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["results"][0]
    assert main(args) == 0
    second = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["results"][0]
    # MAGSAC++ is randomized, but on the same matches its answer varies far below a degree
    assert abs(first["median_dre_deg"] - second["median_dre_deg"]) < 0.5


def test_failures_score_as_misses():
    errors = PairErrors(dre=np.array([1.0, 2.0, np.nan]), dte=np.array([3.0, 10.0, np.nan]),
                        ms=np.array([1.0, 2.0, 3.0]), cpu_ms=np.array([1.0, 1.0, 1.0]))
    s = summarize(errors)
    assert s["failures"] == 1 and s["pairs"] == 3
    assert s["median_max_deg"] == 10.0 and s["median_dre_deg"] == 2.0
    assert s["success_rate"] == pytest.approx(1 / 3)
    assert s["ms_per_pair"] == pytest.approx(2.0) and s["cpu_ms_per_pair"] == pytest.approx(1.0)
    # one pair at 3 deg among three, SuperGlue's trapezoid: recall rises linearly to 1/3 at 3 deg,
    # then stays: AUC@5 = (3 / 2 + 2) (1/3) / 5
    assert s["auc5"] == pytest.approx(7 / 30)


def test_bad_selections_are_one_line_errors(capsys):
    assert main(["bench-pairs", "--outliers", "0.5,1.2"]) == 2
    assert "--outliers" in capsys.readouterr().err
    with pytest.raises(BenchmarkError):
        select_solvers(Config(), " , ")


def test_all_means_the_prior_and_baselines_then_every_shipped_model():
    from epigraph_vo.apps.pair_benchmark import benchmark_names, network_models
    from epigraph_vo.solvers.network import MODELS_DIR
    assert benchmark_names("all") == ["straight-prior", "ransac", "magsac", "poselib",
                                      *network_models()]
    for path in MODELS_DIR.glob("*.pt"):  # every shipped checkpoint offers at least one head
        assert any(name.startswith(f"{path.stem}/") for name in network_models())
    assert benchmark_names(" magsac, gcn3gat/nullspace ") == ["magsac", "gcn3gat/nullspace"]


def test_the_straight_prior_ignores_the_matches(capsys):
    assert main(["bench-pairs", "--pairs", "3", "--outliers", "0,0.9", "--models",
                 "straight-prior", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["results"]
    assert rows[0]["median_max_deg"] == rows[1]["median_max_deg"]  # same motions, any outliers
    assert rows[0]["median_max_deg"] < 10.0  # car-like motion: straight ahead is nearly right
    assert main(["bench-pairs", "--pairs", "3", "--outliers", "0", "--models", "straight-prior",
                 "--sim", "mode=general", "--json"]) == 0
    general = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert general["mode"] == "general" and general["results"][0]["median_max_deg"] > 10.0


def test_pairs_that_are_not_a_cars_are_solved_without_the_cars_arc(caplog):
    """``--sim mode=general`` draws hand-held 6-DoF motion, which steps sideways as no car does:
    the run says so and turns the consensus' arc off; car pairs keep it."""
    import logging

    with caplog.at_level(logging.INFO, logger="epigraph_vo.commands.bench_pairs"):
        assert main(["bench-pairs", "--pairs", "1", "--outliers", "0", "--models", "magsac",
                     "--sim", "mode=general"]) == 0
    assert "general motion is not a car's: the consensus' arc is off" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="epigraph_vo.commands.bench_pairs"):
        assert main(["bench-pairs", "--pairs", "1", "--outliers", "0", "--models", "magsac"]) == 0
    assert "arc is off" not in caplog.text


def test_a_paired_comparison_counts_the_pairs_and_brackets_the_difference_of_medians():
    from epigraph_vo.apps.pair_benchmark import FAILED_DEG, TIE_DEG, paired_comparison
    rng = np.random.default_rng(3)
    b = rng.uniform(0.1, 1.0, 200)
    a = 0.5 * b  # twice as precise on every pair
    a[:20] = b[:20]  # the same pose on 20
    a[20] = np.nan  # a failure scores FAILED_DEG, a loss
    r = paired_comparison(a, b)
    assert r["pairs"] == 200 and r["tied"] == pytest.approx(0.1) and r["worse"] == pytest.approx(0.005)
    assert r["better"] == pytest.approx(0.895)
    # over the 199 pairs both solve: 20 ratios of 1 and 179 of 0.5
    assert r["gmean_ratio"] == pytest.approx(np.exp((179 * np.log(0.5)) / 199))
    filled = np.where(np.isnan(a), FAILED_DEG, a)
    assert r["median_diff_deg"] == pytest.approx(np.median(filled) - np.median(b))
    lo, hi = r["median_diff_ci95"]
    assert lo < r["median_diff_deg"] < hi < 0  # clearly better: the interval excludes zero
    same = paired_comparison(b, b + TIE_DEG / 2)  # within a tie: the same poses
    assert same["tied"] == 1.0 and same["gmean_ratio"] == pytest.approx(1.0, abs=1e-2)
    assert same["median_diff_ci95"][0] <= 0 <= same["median_diff_ci95"][1] + TIE_DEG
    assert paired_comparison(np.full(3, np.nan), np.full(3, np.nan))["gmean_ratio"] is None
    with pytest.raises(BenchmarkError):
        paired_comparison(a, b[:10])


def test_paired_rows_take_the_best_classical_solver_of_each_group_as_reference():
    from epigraph_vo.apps.pair_benchmark import paired_rows, paired_table
    errors = lambda e: PairErrors(dre=np.asarray(e, float), dte=np.zeros(len(e)),  # noqa: E731
                                  ms=np.ones(len(e)), cpu_ms=np.ones(len(e)))
    per_pair = {"d=1": {"magsac": errors([1.0, 2.0, 3.0]), "poselib": errors([0.5, 1.0, 1.5]),
                        "ransac": errors([0.1, 0.1, 0.1]), "net": errors([0.4, 1.1, 1.4])},
                "d=5": {"magsac": errors([1.0, 1.0, 1.0]), "poselib": errors([2.0, 2.0, 2.0]),
                        "net": errors([1.0, 1.0, 1.0])}}
    rows = [{"group": g, "method": m, **summarize(e)} for g, by in per_pair.items() for m, e in by.items()]
    paired = {r["group"]: r for r in paired_rows(rows, per_pair)}
    assert [r["method"] for r in paired_rows(rows, per_pair)] == ["net", "net"]  # not the classical rows
    assert paired["d=1"]["reference"] == "poselib"  # RANSAC is not a reference, however good
    assert paired["d=1"]["better"] == pytest.approx(2 / 3) and paired["d=1"]["worse"] == pytest.approx(1 / 3)
    assert paired["d=5"]["reference"] == "magsac" and paired["d=5"]["tied"] == 1.0
    assert "| d=5 | net | magsac | 0 / 100 / 0 | 1.000 |" in paired_table(list(paired.values()), "spacing")
    assert paired_rows(rows, {"d=1": {"net": per_pair["d=1"]["net"]}}) == []  # no reference ran


def test_bench_pairs_compares_the_network_with_the_best_classical_solver_pair_by_pair(capsys):
    assert main(["bench-pairs", "--pairs", "3", "--outliers", "0.3", "--models",
                 "magsac,poselib,gcn3gat/nullspace", "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert any(line.startswith("| 0.3 | gcn3gat/nullspace | ") and line.count("/") >= 3 for line in out)
    paired = json.loads(out[-1])["paired"]
    assert len(paired) == 1 and paired[0]["method"] == "gcn3gat/nullspace"
    assert paired[0]["reference"] in ("magsac", "poselib") and paired[0]["pairs"] == 3
    assert paired[0]["better"] + paired[0]["tied"] + paired[0]["worse"] == pytest.approx(1.0)
