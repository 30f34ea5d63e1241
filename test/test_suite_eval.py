"""eval-sequence, match-stats and tsne end to end on a rendered 12-frame street drive."""
import json
import shutil

import numpy as np
import pytest

from epigraph_vo.cli import main
from epigraph_vo.config import ConfigError, SimulatorConfig, load_suite
from epigraph_vo.data.simulator import make_simulator
from terminal import sigint_at_default

PNG = b"\x89PNG\r\n\x1a\n"
FAST = ["--set", "pipeline.matcher.sift_features=800", "ba_profile=false", "match_stats_pairs=4",
        "--no-progress"]
WITH_BA = ["--set", "pipeline.matcher.sift_features=800", "match_stats_pairs=4", "--no-progress"]


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    root = tmp_path_factory.mktemp("street") / "kitti"
    assert main(["render", "--out", str(root), "--frames", "12", "--seed", "1"]) == 0
    return root / "sequences" / "00"


@pytest.fixture(scope="module")
def suite_run(sequence, tmp_path_factory):
    out = tmp_path_factory.mktemp("eval")
    # a live stream's gap rule (0.15 s) below the 0.2 s spacing: the suite's strides are no break
    args = ["eval-sequence", "--sequence", str(sequence), "--spacing", "0.1,0.2", "--models", "none",
            "--out", str(out), *WITH_BA[:-1], "pipeline.odometry.max_gap_s=0.15", "--no-progress"]
    assert main(args) == 0
    return out / "latest"


def _report(run):
    return json.loads((run / "report.json").read_text())


def test_report_has_every_solver_at_every_spacing(suite_run):
    report = _report(suite_run)
    assert report["spacings"] == [{"spacing_s": 0.1, "offset": 1, "starts": [0]},
                                  {"spacing_s": 0.2, "offset": 2, "starts": [0]}]
    rows = {(r["label"], r["spacing_s"]): r for r in report["runs"]}
    assert set(rows) == {(s, d) for s in ("ransac", "magsac", "poselib") for d in (0.1, 0.2)}
    for (label, spacing), row in rows.items():
        assert row["n_frames"] == (12 if spacing == 0.1 else 6)  # every d-th frame
        assert row["n_lost"] == 0
        # every frame but the first is the solver's pose against its keyframe or the previous frame
        assert row["tracked_by"]["first frame"] == 1 and sum(row["tracked_by"].values()) == row["n_frames"]
        assert row["tracked_by"]["keyframe"] + row["tracked_by"]["previous frame"] == row["n_frames"] - 1
        assert set(row["metrics"]) >= {"ate_rmse", "ape_t_mean", "dte_mean", "dre_mean",
                                       "kitti_t_rel", "kitti_r_rel", "scale_ratio"}
        assert row["metrics"]["kitti_t_rel"] is None  # 11 m is shorter than KITTI's 100 m segments
        assert row["runtime_ms"]["preprocessing"] <= row["runtime_ms"]["total"]
        assert row["runtime_ms"]["network"] is None and row["runtime_ms"]["solver"] > 0
        # the drive is recovered: position error a small share of its length after Sim(3)
        assert row["metrics"]["ate_rmse"] < 0.1 * row["metrics"]["length_m"]
        assert (suite_run / row["dir"] / "trajectory.kitti").read_text().count("\n") == row["n_frames"]


def test_ablation_says_why_it_is_skipped_and_ba_is_profiled(suite_run):
    report = _report(suite_run)
    assert "network model" in report["ablation"]["skipped"]
    ba = report["ba"]
    assert ba["label"] == "ransac" and ba["spacing_s"] == 0.1  # no network: the first baseline
    assert ba["profile_ms"]["window_ms"]["n"] >= 1 and ba["profile_ms"]["window_ms"]["median"] > 0
    assert ba["with_ba"]["ba"] and not ba["without_ba"]["ba"]
    assert (suite_run / ba["with_ba"]["dir"] / "timing.json").is_file()
    md = (suite_run / "report.md").read_text()
    for heading in ("## Accuracy per solver and spacing", "### 0.1 s (1 frame apart)",
                    "### 0.2 s (2 frames apart)", "## Runtime per frame", "## k-NN variant ablation",
                    "## Local bundle adjustment profile", "## Matcher statistics",
                    "## Tracking chain per solver and spacing"):
        assert heading in md
    assert "| solver | first frame | keyframe |" in md and "| ransac | 1 | 5 |" in md  # 0.2 s: 6 frames
    accuracy, runtime = md.split("## Runtime per frame")[0], md.split("## Runtime per frame")[1]
    assert accuracy.count("| ransac |") == 2 and accuracy.count("| magsac |") == 2  # one per spacing
    assert runtime.count("| ransac | 0.") == 2 and runtime.count("| magsac | 0.") == 2


def test_matcher_statistics_count_consistent_matches(suite_run):
    rows = _report(suite_run)["match_stats"]["rows"]
    assert [(r["spacing_s"], r["offset"], r["n_pairs"]) for r in rows] == [(0.1, 1, 4), (0.2, 2, 4)]
    for r in rows:
        assert 0 < r["consistent_mean"] <= r["matches_mean"]
        assert r["ratio"] > 0.5  # rendered texture and SIFT: most matches are right


def test_plots_for_each_spacing(suite_run):
    plots = _report(suite_run)["plots"]
    assert sorted(plots) == sorted(f"{kind}_{s}.png" for kind in ("trajectories", "error_distance", "dte_dre")
                                   for s in ("0.1s", "0.2s"))
    for name in plots:
        assert (suite_run / name).read_bytes()[:8] == PNG


def test_saved_config_reruns_the_same_suite(suite_run, sequence, tmp_path, capsys):
    cfg = load_suite(suite_run / "config_used.yaml")
    assert cfg.spacings == [0.1, 0.2] and cfg.models == [] and cfg.pipeline.matcher.sift_features == 800
    assert main(["match-stats", "--sequence", str(sequence), "--config", str(suite_run / "config_used.yaml"),
                 "--out", str(tmp_path), "--no-progress"]) == 0
    again = json.loads((tmp_path / "latest" / "match_stats.json").read_text())
    assert again["rows"] == _report(suite_run)["match_stats"]["rows"]  # same pairs, same counts
    assert "| 0.2 | 2 | 4 |" in capsys.readouterr().out


def test_a_pipeline_config_file_is_the_pipeline_section(tmp_path):
    path = tmp_path / "vo.yaml"
    path.write_text("graph:\n  k: 8\nsolver:\n  method: ransac\n")
    cfg = load_suite(path)
    assert cfg.pipeline.graph.k == 8 and cfg.pipeline.solver.method == "ransac"
    path.write_text("spacings: [0.5]\npipeline:\n  graph:\n    kk: 1\n")
    with pytest.raises(ConfigError, match=r"vo\.yaml: unknown config key 'pipeline\.graph\.kk'"):
        load_suite(path)


def test_match_stats_over_all_pairs(sequence, capsys):
    assert main(["match-stats", "--sequence", str(sequence), "--spacing", "0.5", "--max-pairs", "0",
                 "--no-progress", "--set", "pipeline.matcher.sift_features=800"]) == 0
    assert "| 0.5 | 5 | 7 |" in capsys.readouterr().out  # 12 frames: pairs (0, 5) .. (6, 11)


@pytest.fixture
def one_torch_thread():
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny graphs: threads only contend on the shared cores
    yield
    torch.set_num_threads(before)


def test_tsne_of_a_random_tiny_model(sequence, tmp_path, one_torch_thread):
    import torch

    from epigraph_vo.config import NetworkConfig
    from epigraph_vo.network.checkpoint import save_checkpoint
    from epigraph_vo.network.model import build_network

    from epigraph_vo.config import RegressorConfig
    from epigraph_vo.regressors.checkpoint import save_regressor
    from epigraph_vo.regressors.models import build_regressor

    torch.manual_seed(0)
    net = NetworkConfig(hidden=16, gat_heads=2)
    save_checkpoint(tmp_path / "tiny.pt", build_network(net), net)
    cnn = RegressorConfig(architecture="posenet", width=4, input_size=[64, 32])
    save_regressor(tmp_path / "cnn.pt", build_regressor(cnn), cnn)
    out = tmp_path / "tsne"
    assert main(["tsne", "--sequence", str(sequence), "--model", str(tmp_path / "tiny.pt"), "--spacing", "0.2",
                 "--out", str(out), "--no-progress", "--set", "tsne.max_pairs=6",
                 "tsne.nodes_per_pair=16", "pipeline.matcher.sift_features=800",
                 f"tsne.regressors=[{tmp_path / 'cnn.pt'}]"]) == 0
    png = (out / "latest" / "tsne.png").read_bytes()
    assert png[:8] == PNG and int.from_bytes(png[16:20], "big") > 3 * 6 * 100  # three panels wide
    emb = np.load(out / "latest" / "embeddings.npz")
    assert emb[f"regressor_2d/{tmp_path / 'cnn.pt'}"].shape == (6, 2)  # the CNN beside, same pairs
    assert emb["pooled"].shape == (6, 16) and emb["pooled_2d"].shape == (6, 2)
    assert (np.diff(emb["pair_frames"], axis=1) == 2).all()  # --spacing 0.2 s at 10 Hz
    assert emb["nodes"].shape == (6 * 16, 16) and emb["nodes_2d"].shape == (6 * 16, 2)
    assert np.median(emb["node_sampson"]) < 1e-4  # most graph nodes agree with the true E


def test_no_ground_truth_is_one_line_and_exit_2(sequence, tmp_path, capsys):
    bare = tmp_path / "sequences" / "00"
    shutil.copytree(sequence, bare)  # no ROOT/poses/00.txt beside it
    assert main(["eval-sequence", "--sequence", str(bare), "--models", "none", "--out",
                 str(tmp_path / "out"), *FAST]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bare) in err and "ground truth" in err
    assert not (tmp_path / "out" / "latest").exists()


def test_bad_spacing_is_one_line_and_exit_2(sequence, tmp_path, capsys):
    assert main(["match-stats", "--sequence", str(sequence), "--spacing", "0.1,fast"]) == 2
    assert "--spacing" in capsys.readouterr().err


def test_a_bag_gives_the_same_statistics_as_its_folder(sequence, tmp_path, capsys):
    bag = tmp_path / "street_bag"
    assert main(["kitti2bag", "--sequence", str(sequence), "--out", str(bag)]) == 0
    common = ["--spacing", "0.5", "--max-pairs", "3", "--no-progress", "--set", "pipeline.matcher.sift_features=800"]
    capsys.readouterr()
    assert main(["match-stats", "--bag", str(bag), *common]) == 0
    from_bag = capsys.readouterr().out
    assert main(["match-stats", "--sequence", str(sequence), *common]) == 0
    assert from_bag == capsys.readouterr().out and "| 0.5 | 5 | 3 |" in from_bag


def test_a_spacing_longer_than_the_sequence_is_refused_before_any_run(sequence, tmp_path, capsys):
    assert main(["eval-sequence", "--sequence", str(sequence), "--spacing", "0.1,1.5", "--models", "none",
                 "--out", str(tmp_path), *FAST]) == 2
    assert "1.5 s is 15 frames" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_streams_from_several_first_frames_are_scored_and_their_median_reported(sequence, tmp_path):
    """``--starts 3`` at 3 frames apart: the streams from frames 0, 1 and 2, each scored; the
    report gives each one's ATE and the median; the runtime table keeps the streams from 0."""
    import statistics

    args = ["eval-sequence", "--sequence", str(sequence), "--spacing", "0.1,0.3", "--starts", "3",
            "--models", "none", "--classical", "magsac", "--out", str(tmp_path), *FAST]
    assert main(args) == 0
    run = tmp_path / "latest"
    report = _report(run)
    assert report["spacings"] == [{"spacing_s": 0.1, "offset": 1, "starts": [0]},
                                  {"spacing_s": 0.3, "offset": 3, "starts": [0, 1, 2]}]
    rows = {(r["spacing_s"], r["start"]): r for r in report["runs"]}
    assert set(rows) == {(0.1, 0), (0.3, 0), (0.3, 1), (0.3, 2)}
    for (spacing, start), row in rows.items():
        stamps = [float(line.split()[0]) for line in
                  (run / row["dir"] / "trajectory.tum").read_text().splitlines() if line.strip()]
        assert row["n_frames"] == len(stamps) == (12 if spacing == 0.1 else 4)
        assert stamps[0] == pytest.approx(0.1 * start) and np.diff(stamps) == pytest.approx(0.1 * row["offset"])
        assert row["aligned"] and row["metrics"]["ate_rmse"] < 0.1 * row["metrics"]["length_m"]
    assert len({rows[(0.3, k)]["dir"] for k in range(3)}) == 3  # one folder per stream
    md = (run / "report.md").read_text()
    accuracy, runtime = md.split("## Runtime per frame")
    median = statistics.median(rows[(0.3, k)]["metrics"]["ate_rmse"] for k in range(3))
    assert "| solver | from 0 | from 1 | from 2 | median |" in accuracy
    assert f"| {median:.3f} (3 of 3) |" in accuracy
    assert runtime.count("| magsac | 0.") == 2  # the streams from frame 0 at each spacing


def test_a_start_that_leaves_too_few_frames_is_refused_before_any_run(sequence, tmp_path, capsys):
    """12 frames 5 apart from frame 4: frames 4 and 9, too few to align."""
    assert main(["eval-sequence", "--sequence", str(sequence), "--spacing", "0.5", "--starts", "5",
                 "--models", "none", "--out", str(tmp_path), *FAST]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "from frame 4" in err
    assert list(tmp_path.iterdir()) == []
    assert main(["eval-sequence", "--sequence", str(sequence), "--starts", "0", "--models", "none",
                 "--out", str(tmp_path), *FAST]) == 2
    assert "--starts" in capsys.readouterr().err


def test_ctrl_c_leaves_no_results_folder(sequence, tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "epigraph_vo.cli", "eval-sequence", "--sequence", str(sequence),
           "--spacing", "0.1,0.2", "--models", "none", "--out", str(out), *FAST]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=sigint_at_default)
    deadline = time.monotonic() + 60
    while not list(out.glob(".*.partial/*/runs")) and time.monotonic() < deadline:
        time.sleep(0.05)  # wait until the first pipeline run is being written
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    # 130 from the CLI; now and then the interpreter re-raises SIGINT on its way out (replay
    # does the same): a shell reports both as 130
    assert proc.returncode in (130, -signal.SIGINT), err.decode()[-500:]
    assert "interrupted" in err.decode()
    assert not out.exists()  # no stamp folder, no partial one, no latest link, not even the base it made


def test_the_graph_keys_reach_the_network_and_conflicting_features_are_refused():
    """The config's graph section is the network's: an ablation variant, k and tau take
    effect; node features other than the checkpoint's are refused with the keys to set."""
    from epigraph_vo import config
    from epigraph_vo.solvers.network import NetworkSolverError, make_network_solver

    cfg = config.from_dict({"solver.model": "gcn3gat/nullspace", "graph.variant": "mutual",
                            "graph.k": 9, "graph.tau": 1e-4})
    solver = make_network_solver(cfg)
    assert solver.graph_cfg == cfg.graph and solver.graph_cfg.variant == "mutual"
    sim = make_simulator(SimulatorConfig(n_matches=400))
    p = sim.pair(4242, 0, outlier_ratio=0.5)
    pruned = solver.solve(p.matches, p.K0, p.K1)
    every = make_network_solver(config.from_dict({"solver.model": "gcn3gat/nullspace"})).solve(
        p.matches, p.K0, p.K1)
    assert every.n_nodes == len(p) and pruned.n_nodes < 0.8 * len(p)  # tau 1e-4 prunes
    coordinates = config.from_dict({"graph.node_features": "coordinates", "graph.e0_method": "ransac"})
    with pytest.raises(NetworkSolverError, match="reads 15 residuals node features; this config builds 6"):
        make_network_solver(coordinates)


def test_a_run_that_cannot_be_aligned_is_reported_and_the_evaluation_goes_on(sequence, tmp_path):
    """Every frame lost (min_matches out of reach): the constant-velocity poses never leave the
    origin, no Sim(3) alignment exists, and the row says so instead of ending the command."""
    args = ["eval-sequence", "--sequence", str(sequence), "--spacing", "0.1", "--models", "none",
            "--classical", "magsac,poselib", "--out", str(tmp_path),
            *FAST[:-1], "pipeline.odometry.min_matches=100000", "--no-progress"]
    assert main(args) == 0
    report = _report(tmp_path / "latest")
    assert len(report["runs"]) == 2
    for row in report["runs"]:
        assert row["aligned"] is False and row["note"].startswith("not aligned")
        assert row["metrics"]["ate_rmse"] is None and row["n_lost"] > 0
    assert "magsac (not aligned)" in (tmp_path / "latest" / "report.md").read_text()
