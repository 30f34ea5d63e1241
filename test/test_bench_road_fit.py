"""benchmarks/bench_road_fit.py on a short rendered street: the road fit under the true pose, one
table row per ``ground_min_y``, and a sequence without ground truth refused in one line."""
import pytest

from scripts import BENCHMARKS, load_script


@pytest.fixture(scope="module")
def bench():
    return load_script(BENCHMARKS / "bench_road_fit.py")


def test_one_row_per_fit_min_y_and_offset_and_the_near_road_measured_within_ten_percent(bench, tmp_path, capsys):
    from epigraph_vo import cli

    assert cli.main(["render", "--out", str(tmp_path / "kitti"), "--frames", "12", "--seed", "5",
                     "--size", "1241", "376"]) == 0
    seq = tmp_path / "kitti" / "sequences" / "00"
    assert bench.main(["--sequence", str(seq), "--min-y", "0.02,0.1", "--every", "2", "--offsets", "1,5"]) == 0
    rows = {tuple(c.strip() for c in line.split("|")[1:4]): line.split("|")[4:-1]
            for line in capsys.readouterr().out.splitlines() if line.startswith(("| matched", "| direct"))}
    assert set(rows) == {(f, y, d) for f in ("matched", "direct") for y in ("0.02", "0.1") for d in ("1", "5")}
    for (fit, y, d), cells in rows.items():
        fitted, total = (int(v) for v in cells[0].split(" of "))
        assert total == 4  # starts 0, 2, 4, 6
        if y == "0.1" and (fit == "direct" or d == "1"):  # the near road, to 10 %
            assert fitted > 0 and float(cells[1]) == pytest.approx(1.0, abs=0.1), (fit, y, d, cells)


def test_an_unknown_fit_is_refused_in_one_line(bench, capsys):
    assert bench.main(["--sequence", "x", "--fits", "matched,dense"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--fits matched,dense" in err[0]


def test_a_sequence_without_ground_truth_is_refused_in_one_line(bench, tmp_path, capsys):
    from epigraph_vo import cli

    assert cli.main(["render", "--out", str(tmp_path / "kitti"), "--frames", "4", "--seed", "5"]) == 0
    (tmp_path / "kitti" / "poses" / "00.txt").unlink()
    capsys.readouterr()  # the render's progress
    assert bench.main(["--sequence", str(tmp_path / "kitti" / "sequences" / "00")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no ground truth" in err[0]
