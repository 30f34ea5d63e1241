"""`make demo`'s job end to end: vo_node over DDS, fed by the bag player, evaluated."""
import json

from epigraph_vo.ros import demo


def test_demo_replays_the_sample_bag_through_the_node_and_scores_it(tmp_path, capsys):
    out = tmp_path / "demo"
    assert demo.main(["--out", str(out), "--rate", "2.0", "--param", "solver.method:=magsac"]) == 0
    printed = capsys.readouterr().out
    assert "ATE RMSE [m]" in printed and "received" in printed
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["received"] >= 0.9 * metrics["images"] == 90
    assert metrics["ate_rmse"] < 0.05 * metrics["length_m"]
    for name in ("metrics.txt", "trajectory.png", "trajectory.kitti", "trajectory.tum", "vo_node.log"):
        assert (out / name).stat().st_size > 0


def test_tail_gives_the_last_lines_of_the_node_log_and_nothing_for_a_missing_one(tmp_path):
    log = tmp_path / "vo_node.log"
    log.write_text("".join(f"line {i}\n" for i in range(100)))
    assert demo.tail(log, 3) == "line 97\nline 98\nline 99"
    assert demo.tail(tmp_path / "missing.log") == ""
