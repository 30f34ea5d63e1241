"""benchmarks/bench_road_fit.py on a short rendered street: the road fit under the true pose, one
table row per ``ground_min_y``, and a sequence without ground truth refused in one line."""
import pytest

from scripts import BENCHMARKS, load_script


@pytest.fixture(scope="module")
def bench():
    return load_script(BENCHMARKS / "bench_road_fit.py")


def test_one_row_per_min_y_and_the_near_road_measured_within_ten_percent(bench, tmp_path, capsys):
    from epigraph_vo import cli

    assert cli.main(["render", "--out", str(tmp_path / "kitti"), "--frames", "12", "--seed", "5",
                     "--size", "1241", "376"]) == 0
    seq = tmp_path / "kitti" / "sequences" / "00"
    assert bench.main(["--sequence", str(seq), "--min-y", "0.02,0.1", "--every", "2"]) == 0
    rows = {line.split("|")[1].strip(): line.split("|")[2:-1]
            for line in capsys.readouterr().out.splitlines() if line.startswith("| 0.")}
    assert set(rows) == {"0.02", "0.1"}
    fitted, total = (int(v) for v in rows["0.1"][0].split(" of "))
    assert total == 4 * 3 and 0 < fitted <= total  # starts 0, 2, 4, 6; offsets 1, 3, 5
    assert float(rows["0.1"][1]) == pytest.approx(1.0, abs=0.1)  # the near road, to 10 %


def test_a_sequence_without_ground_truth_is_refused_in_one_line(bench, tmp_path, capsys):
    from epigraph_vo import cli

    assert cli.main(["render", "--out", str(tmp_path / "kitti"), "--frames", "4", "--seed", "5"]) == 0
    (tmp_path / "kitti" / "poses" / "00.txt").unlink()
    capsys.readouterr()  # the render's progress
    assert bench.main(["--sequence", str(tmp_path / "kitti" / "sequences" / "00")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no ground truth" in err[0]
