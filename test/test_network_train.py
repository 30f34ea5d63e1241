"""A 2-step training run end to end: outputs, CSV log, best checkpoint, resume, CLI errors."""
import csv

import pytest
import torch
import yaml

from epigraph_vo import config
from epigraph_vo.cli import main
from epigraph_vo.network.checkpoint import load_network, read_checkpoint
from epigraph_vo.network.train import TrainError, train

TINY = {
    "epochs": 1, "batch_size": 4, "lr": 1.0e-3, "num_threads": 1,
    "network": {"hidden": 16, "reweight_iterations": 1},
    "data": {"pairs": 10, "val_fraction": 0.2, "sim": {"n_matches": 200}},
}


def write_tiny(tmp_path, **changes) -> str:
    data = yaml.safe_load(yaml.safe_dump(TINY))
    data.update(changes)
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_two_steps_write_a_loadable_best_checkpoint_and_a_log(tmp_path):
    cfg = config.load_train(write_tiny(tmp_path))
    out = tmp_path / "run"
    metrics = train(cfg, out)
    assert {p.name for p in out.iterdir()} == {"best.pt", "last.pt", "train_log.csv", "train.yaml"}
    rows = list(csv.DictReader(open(out / "train_log.csv")))
    assert len(rows) == 1 and rows[0]["epoch"] == "1"
    for key in ("train_loss", "val_loss", "val_median_err_deg_regression",
                "val_median_err_deg_nullspace", "val_success_nullspace"):
        assert float(rows[0][key]) == pytest.approx(float(rows[0][key]))  # a number, not NaN
    assert metrics["val_loss"] == pytest.approx(float(rows[0]["val_loss"]))
    model, ckpt = load_network(out / "best.pt")
    assert ckpt["architecture"] == "gcn3gat" and ckpt["train"]["data"]["pairs"] == 10
    assert "10 simulated pairs" in ckpt["data"] and "8 train / 2 validation" in ckpt["data"]
    assert ckpt["metrics"]["val_loss"] == pytest.approx(metrics["val_loss"])
    assert "optimizer" not in ckpt  # the shipped form: weights and provenance only
    # the steps changed the weights away from their seeded initialization
    torch.manual_seed(cfg.seed)
    from epigraph_vo.network.model import build_network
    fresh = build_network(cfg.network).state_dict()
    assert any(not torch.equal(fresh[k], v) for k, v in model.state_dict().items())
    # the config used is saved beside the results and reloads to the same settings
    assert config.load_train(out / "train.yaml") == cfg


def test_resume_continues_from_the_last_epoch(tmp_path):
    out = tmp_path / "run"
    train(config.load_train(write_tiny(tmp_path)), out)
    with pytest.raises(TrainError, match="holds an earlier run"):
        train(config.load_train(write_tiny(tmp_path)), out)
    other = config.load_train(write_tiny(tmp_path, epochs=2), {"network.architecture": "gin_sumpool"})
    with pytest.raises(TrainError, match="--resume with another network than the run's"):
        train(other, out, resume=True)
    train(config.load_train(write_tiny(tmp_path, epochs=2)), out, resume=True)
    rows = list(csv.DictReader(open(out / "train_log.csv")))
    assert [r["epoch"] for r in rows] == ["1", "2"]
    assert read_checkpoint(out / "last.pt")["epoch"] == 2  # epochs completed


def test_init_starts_from_a_checkpoint_and_refuses_another_network(tmp_path):
    first = tmp_path / "first"
    train(config.load_train(write_tiny(tmp_path)), first)
    # lr 0: Adam changes nothing, so the fine-tuned weights are exactly the initial ones
    tuned = tmp_path / "tuned"
    train(config.load_train(write_tiny(tmp_path, lr=0.0, init=str(first / "best.pt"))), tuned)
    start, _ = load_network(first / "best.pt")
    end, _ = load_network(tuned / "best.pt")
    assert all(torch.equal(v, end.state_dict()[k]) for k, v in start.state_dict().items())
    other = config.load_train(write_tiny(tmp_path, init=str(first / "best.pt")),
                              {"network.architecture": "gin_sumpool"})
    with pytest.raises(TrainError, match="init weights are a gcn3gat/nullspace network"):
        train(other, tmp_path / "other")


def test_cli_reports_user_errors_in_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("network:\n  architecture: gcn3gat\n  hiden: 8\n")
    assert main(["train", "--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "bad.yaml" in err and "network.hiden" in err and len(err.splitlines()) == 1
    assert main(["train", "--out", str(tmp_path / "o"), "--resume"]) == 2
    assert "--resume needs" in capsys.readouterr().err
    assert main(["train", "--out", str(tmp_path / "o"), "--set", "lr"]) == 2
    assert "KEY=VALUE" in capsys.readouterr().err
    assert main(["train", "--out", str(tmp_path / "o"), "--set", "data.seed=2026"]) == 2
    assert "data.seed: expected an integer >= 0 and < 1000" in capsys.readouterr().err  # benchmark seeds are never trained on


def test_committed_train_yaml_lists_every_key():
    """config/train.yaml (the shipped models' settings) writes out every key of TrainConfig."""
    from pathlib import Path
    path = Path(__file__).parents[1] / "config" / "train.yaml"
    config.load_train(path)  # valid: no unknown keys, right types
    assert _leaves(yaml.safe_load(path.read_text())) == set(config.flatten(config.TrainConfig())), (
        "config/train.yaml is stale: run .venv/bin/python -c 'from epigraph_vo.network.train import "
        "refresh_train_yaml; refresh_train_yaml(\"config/train.yaml\")'")


def _leaves(d, prefix=""):
    out = set()
    for k, v in d.items():
        out |= _leaves(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}"}
    return out


def test_trains_on_cached_pairs_alone(tmp_path):
    """data.cache: pairs stored by cache-pairs (PairSample npz) instead of the simulator."""
    from epigraph_vo.data.pairs import save_pairs
    from epigraph_vo.data.simulator import make_simulator

    sim = make_simulator(config.SimulatorConfig(n_matches=200))
    save_pairs(tmp_path / "cached.npz", sim.pairs(10, seed=3))
    cfg = config.load_train(write_tiny(tmp_path), {"data.pairs": 0,
                                                   "data.cache": str(tmp_path / "cached.npz")})
    train(cfg, tmp_path / "run")
    _, ckpt = load_network(tmp_path / "run" / "best.pt")
    assert ckpt["data"].startswith("10 cached pairs from ") and "simulated" not in ckpt["data"]


def test_residual_inputs_train_and_a_graph_cache_is_reused(tmp_path):
    """The motion-free inputs (graph residuals, network residuals) train end to end; the built
    graphs land in data.graph_cache and a second run of another architecture reads them."""
    cache = tmp_path / "graphs"
    changes = {"graph": {"tau": 1.0, "e0_method": "poselib", "e0_iterations": 500,
                         "node_features": "residuals"},
               "network": {"hidden": 16, "reweight_iterations": 1, "in_features": 15,
                           "inputs": "residuals"},
               "data": {**TINY["data"], "graph_cache": str(cache)}}
    cfg = config.load_train(write_tiny(tmp_path, **changes))
    metrics = train(cfg, tmp_path / "a")
    assert metrics["val_loss"] > 0
    stored = list(cache.glob("graphs_*.pt"))
    assert len(stored) == 1
    stamp = stored[0].stat().st_mtime_ns
    # another architecture that reads only the fit columns (inputs: fit) trains on the same graphs
    other = config.from_dict({"network": {"architecture": "gin_sumpool", "inputs": "fit"}}, cfg)
    train(other, tmp_path / "b")
    assert [p.stat().st_mtime_ns for p in cache.glob("graphs_*.pt")] == [stamp]
    assert load_network(tmp_path / "a" / "best.pt")[0].inputs == "residuals"
    model, _ = load_network(tmp_path / "b" / "best.pt")
    assert model.inputs == "fit"
    # and a solver runs it on the residual graph it was trained on
    import dataclasses
    from epigraph_vo.data.simulator import make_simulator
    from epigraph_vo.solvers import make_solver
    run = config.load(None)
    run = dataclasses.replace(run, solver=dataclasses.replace(
        run.solver, method="network", model=f"{tmp_path / 'b' / 'best.pt'}/nullspace"))
    pair = make_simulator(config.SimulatorConfig(n_matches=200)).pair(1234, 0, outlier_ratio=0.3)
    est = make_solver(run).solve(pair.matches, pair.K0, pair.K1)
    assert est.R.shape == (3, 3) and len(est.inliers) == 200
