"""benchmarks/bench_ground_scale.py on a short rendered street: its hooks into the odometry (a
re-seeded road fit, a recorder of every fit) must keep up with the core they wrap, or every
frame is lost and the table fills with NaN."""
import sys

import numpy as np
import pytest

from scripts import BENCHMARKS, load_script


@pytest.fixture(scope="module")
def bench():
    sys.path.insert(0, str(BENCHMARKS))  # it imports bench_realtime's replay
    yield load_script(BENCHMARKS / "bench_ground_scale.py")
    sys.path.remove(str(BENCHMARKS))


def test_two_plane_seeds_and_the_sigma_quartiles_on_a_rendered_street(bench, tmp_path, capsys):
    from epigraph_vo import cli

    assert cli.main(["render", "--out", str(tmp_path / "kitti"), "--frames", "16", "--seed", "5"]) == 0
    seq = tmp_path / "kitti" / "sequences" / "00"
    assert bench.main(["--sequence", str(seq), "--solvers", "magsac", "--seeds", "2",
                       "--sigma-quartiles"]) == 0
    out = capsys.readouterr().out
    (row,) = [line for line in out.splitlines() if line.startswith("| magsac |")]
    ates = [float(a) for a in row.split("|")[2].split("/")]
    assert len(ates) == 2 and all(np.isfinite(a) and a < 1.0 for a in ates)  # metres, 16 frames
    quartiles = [line for line in out.splitlines() if line.startswith(("| inverse_depth |", "| direct |"))]
    assert 1 <= len(quartiles) <= 8 and any(q.startswith("| direct |") for q in quartiles)  # road_direct: first
    assert all(np.isfinite(float(q.split("|")[5])) for q in quartiles)


def test_a_sequence_without_ground_truth_is_refused_in_one_line(bench, tmp_path, capsys):
    from epigraph_vo import cli

    assert cli.main(["render", "--out", str(tmp_path / "kitti"), "--frames", "4", "--seed", "5"]) == 0
    (tmp_path / "kitti" / "poses" / "00.txt").unlink()
    assert bench.main(["--sequence", str(tmp_path / "kitti" / "sequences" / "00")]) == 2
    assert "no ground truth" in capsys.readouterr().err
