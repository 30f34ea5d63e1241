"""What the commands do to paths that exist: replace them only with --force and only with a
complete result; leave nothing behind when stopped by Ctrl-C or SIGTERM."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from epigraph_vo import cli
from epigraph_vo.data.bag import BagSequence
from epigraph_vo.data.kitti import format_calib, format_times
from terminal import sigint_at_default

SAMPLE_BAG = Path(__file__).resolve().parents[1] / "bags" / "sample_street"
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "trajectory"


def test_evaluate_force_replaces_json_and_plot(tmp_path):
    (tmp_path / "m.json").write_text("{}\n")
    (tmp_path / "p.png").write_bytes(b"old")
    argv = ["evaluate", "--gt", str(EXAMPLE / "gt.kitti"), "--est", str(EXAMPLE / "est.kitti"),
            "--json", str(tmp_path / "m.json"), "--plot", str(tmp_path / "p.png")]
    assert cli.main(argv) == 2 and (tmp_path / "m.json").read_text() == "{}\n"
    assert cli.main([*argv, "--force"]) == 0
    assert "ate_rmse" in json.loads((tmp_path / "m.json").read_text())
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json", "p.png"]


def test_evaluate_writes_the_format_its_suffix_names(tmp_path):
    assert cli.main(["evaluate", "--gt", str(EXAMPLE / "gt.kitti"), "--est", str(EXAMPLE / "est.kitti"),
                     "--plot", str(tmp_path / "t.svg")]) == 0
    assert b"<svg" in (tmp_path / "t.svg").read_bytes()[:500]


def test_render_kitti2bag_and_bag2kitti_replace_with_force_only(tmp_path):
    ds, bag, back = tmp_path / "ds", tmp_path / "bag", tmp_path / "back"
    render = ["render", "--out", str(ds), "--frames", "3", "--size", "64", "32"]
    assert cli.main(render) == 0
    assert cli.main([*render, "--seed", "1"]) == 2  # taken
    assert cli.main([*render, "--seed", "1", "--force"]) == 0
    seq = ds / "sequences" / "00"
    to_bag = ["kitti2bag", "--sequence", str(seq), "--out", str(bag)]
    assert cli.main(to_bag) == 0
    (bag / "note").write_text("not the bag's")
    assert cli.main(to_bag) == 2 and (bag / "note").exists()
    assert cli.main([*to_bag, "--force"]) == 0
    assert not (bag / "note").exists() and len(BagSequence(bag)) == 3
    to_kitti = ["bag2kitti", "--bag", str(bag), "--out", str(back)]
    assert cli.main(to_kitti) == 0
    assert cli.main(to_kitti) == 2
    assert cli.main([*to_kitti, "--force"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["back", "bag", "ds"]  # no temporaries


def test_replay_refuses_a_taken_out_before_the_run_and_replaces_it_with_force(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["replay", str(SAMPLE_BAG), "--out", str(out), "--max-frames", "3", "--set", "solver.method=magsac"]
    assert cli.main(argv) == 0
    (out / "mine.txt").write_text("notes")
    capsys.readouterr()
    assert cli.main(argv) == 2
    captured = capsys.readouterr()
    assert "exists and is not empty" in captured.err and "odometry" not in captured.err  # no run started
    assert cli.main([*argv, "--force"]) == 0
    assert not (out / "mine.txt").exists() and len((out / "trajectory.kitti").read_text().splitlines()) == 3


def _slow_sequence(root: Path, n: int = 20, blocked_at: int = 10) -> Path:
    """A KITTI sequence whose image ``blocked_at`` is a FIFO: reading it waits for a writer that
    never comes, so a writer is reliably caught midway, with its temporary on disk."""
    seq = root / "sequences" / "00"
    (seq / "image_0").mkdir(parents=True)
    image = (np.random.default_rng(0).random((24, 32)) * 255).astype(np.uint8)
    for i in range(n):
        path = seq / "image_0" / f"{i:06d}.png"
        os.mkfifo(path) if i == blocked_at else cv2.imwrite(str(path), image)
    (seq / "calib.txt").write_text(format_calib(np.array([[30.0, 0, 16], [0, 30.0, 12], [0, 0, 1]])))
    (seq / "times.txt").write_text(format_times(np.arange(n) * 0.1))
    return seq


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, cli.EXIT_TERMINATED), (signal.SIGINT, cli.EXIT_INTERRUPTED)])
def test_a_signal_during_kitti2bag_leaves_nothing(tmp_path, sig, code):
    seq = _slow_sequence(tmp_path / "ds")
    out = tmp_path / "out"
    out.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "epigraph_vo.cli", "kitti2bag", "--sequence", str(seq),
                             "--out", str(out / "bag")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=sigint_at_default)
    try:
        deadline = time.monotonic() + 60
        while not list(out.glob(".bag.*.partial")) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
        assert list(out.glob(".bag.*.partial")), "the writer never started"
        time.sleep(0.2)  # inside the read of the blocked image
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == code, err
    assert err.strip().splitlines()[-1] in ("epigraph-vo kitti2bag: terminated", "epigraph-vo kitti2bag: interrupted")
    assert list(out.iterdir()) == []  # neither the bag nor its .partial temporary
