"""benchmarks/bench_undistortion.py on a short rendered street: the distorted frames as they come
track worse than the pinhole ones, undistorted they track as well, and bad arguments are refused
in one line."""
import pytest

from scripts import BENCHMARKS, load_script


@pytest.fixture(scope="module")
def bench():
    return load_script(BENCHMARKS / "bench_undistortion.py")


def test_undistorting_gives_back_the_pinhole_accuracy(bench, tmp_path, capsys):
    from epigraph_vo import cli

    assert cli.main(["render", "--out", str(tmp_path / "kitti"), "--frames", "16", "--seed", "5",
                     "--size", "640", "192"]) == 0
    seq = tmp_path / "kitti" / "sequences" / "00"
    assert bench.main(["--sequence", str(seq), "--solvers", "poselib"]) == 0
    rows = {r[1]: r for r in ([c.strip() for c in line.split("|")[1:-1]]
                              for line in capsys.readouterr().out.splitlines() if line.startswith("| poselib"))}
    assert set(rows) == {"pinhole", "distorted, as they come", "distorted, undistorted"}
    rot = {name: float(r[3]) for name, r in rows.items()}
    # 16 frames of 640x192 (measured: 0.018, 0.040, 0.026 deg); 200 of 1241x376 in BENCHMARKS
    assert rot["distorted, as they come"] > 1.5 * rot["pinhole"]
    assert rot["distorted, undistorted"] < rot["distorted, as they come"] - 0.3 * (
        rot["distorted, as they come"] - rot["pinhole"])


def test_a_missing_sequence_or_one_frame_is_one_line_and_exit_2(bench, tmp_path, capsys):
    assert bench.main(["--sequence", str(tmp_path / "none")]) == 2
    assert bench.main(["--sequence", str(tmp_path), "--frames", "1"]) == 2
    tmp_path.joinpath("empty").mkdir()
    assert bench.main(["--sequence", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("bench_undistortion: error: ") for line in err)
