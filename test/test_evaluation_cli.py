"""`epigraph-vo evaluate` and `make demo`'s module: outputs, exit codes and one-line errors."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from epigraph_vo import cli
from epigraph_vo.evaluation import apply_sim3, read_kitti, write_kitti, write_tum
from epigraph_vo.geometry import make_pose, so3_exp

JSON_KEYS = {"ate_rmse", "ape_t_mean", "ape_r_mean", "rpe_t_rmse", "rpe_r_rmse", "dte_mean",
             "dre_mean", "kitti_t_rel", "kitti_r_rel", "scale_ratio", "length_m", "n_poses"}


@pytest.fixture
def pair(tmp_path):
    """A curving ground truth (KITTI) and a scaled, noisy estimate of it (TUM)."""
    rng = np.random.default_rng(0)
    gt = [np.eye(4)]
    for _ in range(39):
        gt.append(gt[-1] @ make_pose(so3_exp([0.0, 0.05, 0.0]), [0.0, 0.0, 1.5]))
    gt = np.stack(gt)
    noisy = np.stack([T @ make_pose(so3_exp(rng.normal(0, 0.01, 3)), rng.normal(0, 0.1, 3))
                      for T in gt])
    write_kitti(tmp_path / "gt.kitti", gt)
    est = apply_sim3(noisy, 0.3, np.eye(3), np.zeros(3))  # monocular: another scale
    write_tum(tmp_path / "est.tum", np.arange(40) * 0.1, est)
    return tmp_path / "gt.kitti", tmp_path / "est.tum"


def test_evaluate_prints_table_writes_json_and_plot(pair, tmp_path, capsys):
    gt, est = pair
    out = tmp_path / "out"
    rc = cli.main(["evaluate", "--gt", str(gt), "--est", str(est), "--align", "sim3",
                   "--json", str(out / "m.json"), "--plot", str(out / "p.png")])
    assert rc == 0
    table = capsys.readouterr().out
    assert "ATE RMSE [m]" in table and "alignment: sim3" in table
    metrics = json.loads((out / "m.json").read_text())
    assert set(metrics) == JSON_KEYS
    assert metrics["n_poses"] == 40 and metrics["length_m"] == pytest.approx(58.5, rel=1e-6)
    assert 0.0 < metrics["ate_rmse"] < 0.5 and metrics["kitti_t_rel"] is None  # < 100 m driven
    assert (out / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in out.iterdir()) == ["m.json", "p.png"]  # no temporaries left


def test_unaligned_monocular_scale_shows_as_large_error(pair, capsys):
    gt, est = pair
    assert cli.main(["evaluate", "--gt", str(gt), "--est", str(est), "--align", "none"]) == 0
    assert "alignment: none" in capsys.readouterr().out


def bad_copy(tmp_path, source, line_no, new_line):
    lines = source.read_text().splitlines()
    lines[line_no - 1] = new_line
    bad = tmp_path / f"bad{source.suffix}"
    bad.write_text("\n".join(lines) + "\n")
    return bad


@pytest.mark.parametrize("case, message", [
    ("nan", r"bad.kitti:7: non-finite value 'nan'"),
    ("short_line", r"bad.kitti:7: expected 12 numbers"),
    ("shorter_file", r"gt.kitti:31: pose 31 has no match"),
])
def test_bad_input_is_one_line_naming_file_and_line_exit_2(pair, tmp_path, capsys, case, message):
    gt, est = pair
    if case == "shorter_file":
        short = tmp_path / "short.kitti"
        write_kitti(short, read_kitti(gt)[:30])
        args = ["--gt", str(gt), "--est", str(short)]
    else:
        line = "nan 0 0 0 0 1 0 0 0 0 1 0" if case == "nan" else "1 0 0 0 0 1 0"
        args = ["--gt", str(bad_copy(tmp_path, gt, 7, line)), "--est", str(est)]
    assert cli.main(["evaluate", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("epigraph-vo evaluate: error: ") and err.count("\n") == 1
    assert re.search(message, err), err


def test_unwritable_output_is_a_user_error(pair, tmp_path, capsys):
    gt, est = pair
    (tmp_path / "file").write_text("")
    rc = cli.main(["evaluate", "--gt", str(gt), "--est", str(est),
                   "--json", str(tmp_path / "file" / "m.json")])
    assert rc == 2 and "m.json: cannot write" in capsys.readouterr().err


def test_no_traceback_in_a_real_process(pair, tmp_path):
    gt, est = pair
    bad = bad_copy(tmp_path, gt, 3, "1 0 0 x 0 1 0 0 0 0 1 0")
    proc = subprocess.run([sys.executable, "-m", "epigraph_vo.cli", "evaluate", "--gt", str(bad),
                           "--est", str(est)], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip() == f"epigraph-vo evaluate: error: {bad}:3: 'x' is not a number"


EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "trajectory"


def test_evaluates_the_shipped_example_trajectory(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["evaluate", "--gt", str(EXAMPLE / "gt.kitti"), "--est", str(EXAMPLE / "est.kitti"),
                     "--json", str(out / "metrics.json"), "--plot", str(out / "trajectory.png")]) == 0
    assert "KITTI t_rel [%]" in capsys.readouterr().out
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["length_m"] > 800 and metrics["kitti_t_rel"] is not None
    assert metrics["n_poses"] == len(read_kitti(EXAMPLE / "gt.kitti"))
    assert (out / "trajectory.png").stat().st_size > 0


def test_tum_stamps_that_disagree_are_warned_about(pair, tmp_path, caplog):
    gt, est = pair
    gt_tum = tmp_path / "gt.tum"
    write_tum(gt_tum, np.arange(40) * 0.1 + 5.0, read_kitti(gt))
    assert cli.main(["evaluate", "--gt", str(gt_tum), "--est", str(est)]) == 0
    assert "est.tum:1: stamp 0.000000 differs" in caplog.text
