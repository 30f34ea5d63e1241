"""benchmarks/bench_road_sigma.py on a short rendered street: the aligned fits of a replay banded
by their best correlation, each band's sigma the one ``_rel_sigma`` gives it, and bad arguments
refused in one line."""
import pytest

from scripts import BENCHMARKS, load_script


@pytest.fixture(scope="module")
def bench():
    return load_script(BENCHMARKS / "bench_road_sigma.py")


def test_the_fits_of_a_replay_banded_by_correlation(bench, tmp_path, capsys):
    from epigraph_vo import cli
    from epigraph_vo.odometry.road_alignment import _rel_sigma

    assert cli.main(["render", "--out", str(tmp_path / "kitti"), "--frames", "12", "--seed", "5",
                     "--size", "640", "192"]) == 0
    seq = tmp_path / "kitti" / "sequences" / "00"
    assert bench.main(["--sequence", str(seq), "--steps", "1,2", "--solver", "magsac"]) == 0
    rows = [[c.strip() for c in line.split("|")[1:-1]] for line in capsys.readouterr().out.splitlines()
            if line.startswith("| 0.") or line.startswith("| 1.")]
    assert rows and sum(int(r[1]) for r in rows) >= 11 + 5  # a fit for (nearly) every pair of both replays
    for band, n, spread, gross, sigma in rows:
        lo, hi = (float(v) for v in band.split("-"))
        assert _rel_sigma(hi) <= float(sigma) + 1e-3 and float(sigma) <= _rel_sigma(lo) + 1e-3
        assert float(spread) < 0.1  # the renders' near road, 1-2 frames apart


def test_bad_steps_or_no_ground_truth_are_refused_in_one_line(bench, tmp_path, capsys):
    assert bench.main(["--sequence", str(tmp_path), "--steps", "1,x"]) == 2
    assert bench.main(["--sequence", str(tmp_path / "sequences" / "00")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "--steps '1,x'" in err[0] and "no ground truth" in err[1]
