"""The suite's bookkeeping: frame striding, pair sampling, runtime split, BA profile table, labels."""
import numpy as np

from epigraph_vo.config import SimulatorConfig, SuiteConfig
from epigraph_vo.data.frame import Frame
from epigraph_vo.data.simulator import make_simulator
from epigraph_vo.apps.match_stats import consistent_matches
from epigraph_vo.apps.report import ba_section, starts_table, tracked_by_table
from epigraph_vo.apps.spacing import StridedFrames, rate_hz_of, sample_pairs, start_frames
from epigraph_vo.apps.suite import SolverSpec, ablated_network, profile_ms, runtime_ms, solver_specs
from epigraph_vo.matching.base import Matches


def _frames(n):
    return [Frame(0.1 * i, np.zeros((2, 2), np.uint8), np.eye(3)) for i in range(n)]


def test_every_dth_frame_of_a_prefix_and_again_on_a_second_pass():
    view = StridedFrames(_frames(12), step=5)
    assert len(view) == 3 and [round(f.stamp, 1) for f in view] == [0.0, 0.5, 1.0]
    assert [round(f.stamp, 1) for f in view] == [0.0, 0.5, 1.0]  # iterable again
    short = StridedFrames(_frames(12), step=2, limit=5)
    assert len(short) == 3 and [round(f.stamp, 1) for f in short] == [0.0, 0.2, 0.4]
    assert rate_hz_of(_frames(5)) == 10.0


def test_streams_from_a_later_first_frame_and_their_starts():
    later = StridedFrames(_frames(12), step=5, start=3)
    assert len(later) == 2 and [round(f.stamp, 1) for f in later] == [0.3, 0.8]
    assert len(StridedFrames(_frames(12), step=2, limit=5, start=5)) == 0
    assert list(StridedFrames(_frames(12), step=2, limit=5, start=5)) == []
    assert start_frames(10, 1) == [0] and start_frames(1, 5) == [0]
    assert start_frames(10, 3) == [0, 3, 7] and start_frames(10, 10) == list(range(10))
    assert start_frames(4, 9) == [0, 1, 2, 3]  # at most d: from frame d is the stream from 0


def test_pairs_are_spread_evenly_and_all_when_unlimited():
    assert sample_pairs(12, 5, 0) == [(i, i + 5) for i in range(7)]
    assert sample_pairs(12, 1, 3) == [(0, 1), (5, 6), (10, 11)]
    assert sample_pairs(4, 5, 10) == []


def test_runtime_split_is_over_tracked_frames_only():
    per_frame = {"matching": [None, 10.0, 20.0], "graph": [None, 2.0, 4.0],
                 "network": [None, 1.0, 1.0], "pose": [None, 0.5, 0.5], "total": [0.3, 14.0, 26.0]}
    r = runtime_ms(per_frame)
    assert r["preprocessing"] == 18.0 and r["matching"] == 15.0 and r["graph"] == 3.0
    assert r["network"] == 1.5 and r["solver"] is None and r["total"] == 20.0 and r["n_tracked"] == 2


def test_ba_profile_table_has_each_stage():
    profile = profile_ms({"window_ms": [10.0, 20.0, 30.0], "residual_ms": [1.0], "jacobian_ms": []})
    assert profile["window_ms"]["n"] == 3 and profile["window_ms"]["median"] == 20.0
    assert profile["jacobian_ms"] == {"n": 0}
    row = {"metrics": dict.fromkeys(("ate_rmse", "ape_t_mean", "ape_r_mean", "dte_mean", "dre_mean",
                                     "kitti_t_rel", "kitti_r_rel", "scale_ratio"), 1.0), "n_lost": 0}
    md = ba_section({"label": "magsac", "spacing_s": 0.1, "profile_ms": profile,
                     "with_ba": row, "without_ba": row})
    assert "| window | 3 | 20.00 | 20.00 |" in md and "| Jacobians | 0 | n/a |" in md
    assert "| with BA |" in md and "| without BA |" in md


def test_classical_first_then_each_named_model():
    cfg = SuiteConfig(models=["gcn3gat/nullspace"], classical=["magsac"])
    assert [s.label for s in solver_specs(cfg)] == ["magsac", "network:gcn3gat/nullspace"]
    assert SolverSpec("network", "a/b.pt", "soft").slug == "network_a_b_pt_soft_"


def test_the_ablation_runs_the_default_solver_not_the_first_row():
    cfg = SuiteConfig(models=["all"], classical=["magsac"])
    specs = solver_specs(cfg)
    assert specs[1].model.startswith("crossgraph/")  # "all" lists the architectures alphabetically
    assert ablated_network(cfg, specs).model == f"gcn3gat/nullspace@{cfg.pipeline.solver.consensus}"
    chosen = SuiteConfig(models=["all"], ablation_model="gin_sumpool/nullspace@none")
    assert ablated_network(chosen, specs).model == "gin_sumpool/nullspace@none"
    assert ablated_network(cfg, [SolverSpec("magsac")]) is None


def test_consistency_under_the_true_E_separates_inliers_from_outliers():
    sim = make_simulator(SimulatorConfig(n_matches=400, outlier_min=0.4, outlier_max=0.4,
                                         outlier_mix=[1.0, 0.0, 0.0], pixel_noise_px=[0.3, 0.3]))
    pair = sim.pair(5, 0)  # uniform outliers only: near misses may lie on the epipolar line
    matches = Matches(pair.kpts0, pair.kpts1, pair.conf)
    ok = consistent_matches(matches, pair.K0, pair.K1, pair.T_rel, tau=1e-4)
    assert ok[pair.inlier].mean() > 0.95  # noisy inliers stay within tau
    assert ok[~pair.inlier].mean() < 0.1  # random second points rarely fall on the epipolar line


def test_the_starts_table_gives_each_stream_and_the_median_of_the_aligned_ones():
    def row(label, start, ate, lost=0):
        return {"label": label, "start": start, "n_lost": lost, "aligned": ate is not None,
                "metrics": {"ate_rmse": ate}}

    runs = [row("magsac", 0, 1.0), row("magsac", 3, 3.0, lost=2), row("magsac", 7, None, lost=4),
            row("default", 0, 0.5), row("default", 3, 0.7), row("default", 7, 0.9)]
    table = starts_table(runs, [0, 3, 7])
    assert "| solver | from 0 | from 3 | from 7 | median |" in table
    assert "| magsac | 1.000 | 3.000 (2) | not aligned | 2.000 (2 of 3) |" in table
    assert "| default | 0.500 | 0.700 | 0.900 | 0.700 (3 of 3) |" in table


def test_the_tracking_chain_table_sums_each_solvers_streams_and_shows_only_steps_in_use():
    def row(label, **steps):
        return {"label": label, "tracked_by": {"first frame": 1, "keyframe": 0, "runner-up": 0, "lost": 0, **steps}}

    runs = [row("magsac", keyframe=8, lost=1), row("magsac", keyframe=9),
            row("default", keyframe=7, **{"runner-up": 2}), row("default", keyframe=9)]
    table = tracked_by_table(runs)
    assert "| solver | first frame | keyframe | runner-up | lost |" in table
    assert "| magsac | 2 | 17 | 0 | 1 |" in table and "| default | 2 | 16 | 2 | 0 |" in table
    assert tracked_by_table([{"label": "magsac"}]) == ""  # a report written before the field
