"""NetworkSolver behind the solver interface: model names, timings, inliers, and no exceptions."""
import numpy as np
import pytest
import torch

from epigraph_vo import config
from epigraph_vo.config import NetworkConfig, SimulatorConfig
from epigraph_vo.data.simulator import make_simulator
from epigraph_vo.matching.base import Matches
from epigraph_vo.network.checkpoint import save_checkpoint
from epigraph_vo.network.model import build_network
from epigraph_vo.solvers.network import (HEAD_NAMES as HEADS, NetworkSolver, NetworkSolverError,
                                        available_models, benchmark_models, resolve_model,
                                        split_consensus)
from epigraph_vo.solvers import make_solver
from configured import network_solver

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def pair():
    return make_simulator(SimulatorConfig(n_matches=300)).pair(1234, 0, outlier_ratio=0.3)


def untrained(tmp_path, head="nullspace", graph=None):
    cfg = NetworkConfig(hidden=16, head=head, reweight_iterations=1)
    path = tmp_path / f"tiny_{head}.pt"
    torch.manual_seed(0)  # the same random weights in every run
    train = {"graph": graph or {"tau": 1.0}}
    save_checkpoint(path, build_network(cfg), cfg, train=train)
    return path


def test_solve_gives_a_pose_with_timings_and_inliers(tmp_path, pair):
    solver = network_solver(f"{untrained(tmp_path)}/nullspace@none")
    assert solver.graph_cfg == config.Config().graph  # the config's graph, the shipped settings
    est = solver.solve(pair.matches, pair.K0, pair.K1)
    assert est.ok, est.message
    np.testing.assert_allclose(est.R @ est.R.T, np.eye(3), atol=1e-9)
    assert np.linalg.norm(est.t) == pytest.approx(1.0)
    assert est.scale is not None and est.scale > 0
    assert est.inliers.shape == (len(pair),) and est.inliers.sum() >= 8
    assert est.n_nodes == len(pair)  # tau = 1 keeps every match
    assert set(est.timing_ms) == {"graph", "network", "pose", "refine"}
    unrefined = network_solver(f"{untrained(tmp_path)}/nullspace@none", refine_kernel_px=0)
    assert set(unrefined.solve(pair.matches, pair.K0, pair.K1).timing_ms) == {
        "graph", "network", "pose"}
    regression = network_solver(f"{untrained(tmp_path)}/regression@none")
    assert regression.solve(pair.matches, pair.K0, pair.K1).inliers.all()
    # the default: the consensus stage over every match (an untrained network only proposes)
    hybrid = network_solver(f"{untrained(tmp_path)}/nullspace")
    est = hybrid.solve(pair.matches, pair.K0, pair.K1)
    assert est.ok and est.scale is not None and est.message.startswith("consensus: ")
    assert {"consensus", "graph", "network", "pose", "refine", "guided", "select"} == set(est.timing_ms)
    assert (est.inliers & pair.inlier).sum() > 0.8 * est.inliers.sum()


def test_the_consensus_weighs_the_heads_own_answer_among_its_candidates(tmp_path, pair, monkeypatch):
    """The stage's candidates hold the head's pose refined under its weights, what the head alone
    (``@none``) answers: within a degree of it on the same matches (the stage's graph
    starts from PoseLib's E0, the head alone's from its own), and not the unrefined pose."""
    from epigraph_vo.solvers.consensus import ConsensusStage

    path = untrained(tmp_path)
    alone = network_solver(f"{path}/nullspace@none").solve(pair.matches, pair.K0, pair.K1)
    seen = {}
    decide = ConsensusStage.decide

    def spy(self, matches, K0, K1, classical, candidates, weights, timing):
        seen.update({c.source: c for c in candidates})
        return decide(self, matches, K0, K1, classical, candidates, weights, timing)

    monkeypatch.setattr(ConsensusStage, "decide", spy)
    assert network_solver(f"{path}/nullspace").solve(pair.matches, pair.K0, pair.K1).ok
    assert {"nullspace", "nullspace+weighted", "E1"} <= set(seen)
    from epigraph_vo.evaluation.metrics import dre_deg, dte_deg
    weighted = seen["nullspace+weighted"]
    np.testing.assert_allclose(weighted.R @ weighted.R.T, np.eye(3), atol=1e-9)
    # up to t's sign: an untrained head's pose is not the pair's motion, and its cheirality was
    # seen to fall either way between the two runs (about 1 in 12 with unseeded weights)
    assert dre_deg(alone.R, weighted.R) < 1.0 and min(dte_deg(alone.t, weighted.t), dte_deg(-alone.t, weighted.t)) < 1.0
    assert dte_deg(seen["nullspace"].t, weighted.t) > 1e-6


def test_bad_input_is_a_failure_not_an_exception(tmp_path, pair):
    solver = network_solver(str(untrained(tmp_path)))
    few = pair.matches.subset(np.arange(5))
    assert not solver.solve(few, pair.K0, pair.K1).ok
    bad = Matches(pair.kpts0.copy(), pair.kpts1.copy(), pair.conf)
    bad.kpts1[3] = np.nan
    est = solver.solve(bad, pair.K0, pair.K1)
    assert not est.ok and "network" in est.message and est.inliers.shape == (len(pair),)
    assert not solver.solve(pair.matches, np.zeros((3, 3)), pair.K1).ok


def test_model_names_resolve_or_say_what_exists(tmp_path):
    path = untrained(tmp_path, head="regression")
    assert resolve_model(str(path)) == (path, "regression")
    with pytest.raises(NetworkSolverError, match="offers heads regression, not 'nullspace'"):
        resolve_model(f"{path}/nullspace")
    with pytest.raises(NetworkSolverError, match=r"no such network model 'nope/nullspace' \(available: "):
        resolve_model("nope/nullspace")
    assert available_models(tmp_path) == ["tiny_regression/regression"]


def test_the_registry_builds_it_from_the_config(tmp_path):
    cfg = config.from_dict({"solver": {"method": "network", "model": str(untrained(tmp_path))}})
    solver = make_solver(cfg)
    assert isinstance(solver, NetworkSolver) and solver.head == "nullspace"
    # the consensus holds the car's arc the odometry gate holds, and a hand-held config has none
    assert solver.stage.arc_deviation_deg == cfg.odometry.max_arc_deviation_deg < 90
    assert solver.stage.arc_min_support == cfg.solver.arc_min_support
    free = cfg.without_car_arc()
    assert make_solver(free).stage.arc_deviation_deg == 90 and cfg.odometry.max_arc_deviation_deg < 90
    assert free.solver == cfg.solver and free.odometry.max_rotation_dps == cfg.odometry.max_rotation_dps


@pytest.mark.parametrize("model", ["", "gcn3gat/nullspace@none"])
def test_shipped_models_solve_easy_pairs(model):
    """Shipped weights (the default, and a pure nullspace head) on fresh simulated pairs (a seed
    never trained on), 30% outliers: the median max(DRE, DTE) of 6 pairs is a few degrees."""
    from epigraph_vo.evaluation.metrics import dre_deg, dte_deg
    archs = ("gat2gcn", "gcn3gat", "gin_sumpool", "crossgraph")
    assert {f"{a}/{h}" for a in archs for h in HEADS} == set(available_models())
    solver = network_solver(model)
    sim = make_simulator(SimulatorConfig(n_matches=1000))
    errors = []
    for i in range(6):
        p = sim.pair(5151, i, outlier_ratio=0.3)
        est = solver.solve(p.matches, p.K0, p.K1)
        assert est.ok and est.scale > 0  # metres (a prior: the residual inputs carry no scale)
        errors.append(max(float(dre_deg(p.R, est.R)), float(dte_deg(p.t, est.t))))
    assert np.median(errors) < 5.0, errors


def test_the_refinement_lifts_the_nullspace_head_past_its_eight_point_solve():
    """On clean car-like pairs the weighted eight-point solve is biased (short forward baselines);
    the Sampson refinement of the same weights lowers the error (the motion-free model's first
    pass starts from PoseLib's E0, so its eight-point pose is already within half a degree)."""
    from epigraph_vo.evaluation.metrics import dre_deg, dte_deg
    sim = make_simulator(SimulatorConfig(n_matches=1000))
    pairs = [sim.pair(5252, i, outlier_ratio=0.0) for i in range(8)]
    medians = {}
    for kernel in (0.0, 0.5):
        solver = network_solver("gcn3gat/nullspace@none", refine_kernel_px=kernel)
        errors = []
        for p in pairs:
            est = solver.solve(p.matches, p.K0, p.K1)
            errors.append(max(float(dre_deg(p.R, est.R)), float(dte_deg(p.t, est.t))))
        medians[kernel] = float(np.median(errors))
    assert medians[0.5] < min(0.5, 0.9 * medians[0.0]), medians


def _two_motions(rng, n_true=80, n_wrong=160):
    """Matches of a true motion (n_true) and a larger coherent wrong one (n_wrong, as repeated
    structure makes), pixels at f = 370 px; returns (matches, K, R, t) of the true motion."""
    from epigraph_vo.geometry import invert, make_pose, so3_exp
    K = np.array([[370.0, 0, 320], [0, 370.0, 96], [0, 0, 1]])

    def project(T_rel, n):
        X1 = np.column_stack([rng.uniform(-10, 10, n), rng.uniform(-2, 1.5, n), rng.uniform(5, 20, n)])
        T = invert(T_rel)
        X2 = X1 @ T[:3, :3].T + T[:3, 3]
        p1, p2 = X1 @ K.T, X2 @ K.T
        return p1[:, :2] / p1[:, 2:], p2[:, :2] / p2[:, 2:] + rng.normal(size=(n, 2)) * 0.3

    # two motions no one essential matrix explains together (sideways against forward)
    true_T = make_pose(so3_exp([0.0, 0.02, 0.0]), np.array([0.0, 0.0, 1.0]))
    wrong_T = make_pose(so3_exp([0.05, -0.2, 0.0]), np.array([0.9, 0.3, -0.3]))
    a0, a1 = project(true_T, n_true)
    b0, b1 = project(wrong_T, n_wrong)
    matches = Matches(np.vstack([a0, b0]), np.vstack([a1, b1]), np.ones(n_true + n_wrong))
    T = invert(true_T)
    return matches, K, T[:3, :3], T[:3, 3] / np.linalg.norm(T[:3, 3])


def test_the_consensus_keeps_the_classical_floor_and_follows_trusted_weights_only_if_told():
    """Where a larger coherent wrong motion outvotes the true one, PoseLib alone takes it.
    The consensus stage with prior 1 (the classical score) keeps PoseLib's answer: its floor.
    With the network's weights high on the true matches (prior 0.1) the run on the trusted
    matches proposes the true motion, which explains fewer matches than PoseLib's: the support
    gate (min_support 1, the default) keeps the floor; without it (0) the weights decide."""
    from epigraph_vo.evaluation.metrics import dre_deg, dte_deg
    from epigraph_vo.solvers.consensus import ConsensusStage

    def stage(method="poselib", prior=1.0, min_support=1.0):
        return ConsensusStage(method, 1.0, 0.999, 10000, prior=prior, kernel_px=0.5,
                              min_iterations=100, min_support=min_support)

    matches, K, R, t = _two_motions(np.random.default_rng(4))
    weights = np.concatenate([np.full(80, 0.9), np.full(160, 0.05)])
    error = lambda d: max(float(dre_deg(R, d.R)), float(dte_deg(t, d.t)))  # noqa: E731
    floor = stage()
    classical = floor.classical(matches, K, K)
    assert classical["poselib"].ok and error(classical["poselib"]) > 10.0  # PoseLib took the 160
    timing: dict = {}
    kept = floor.decide(matches, K, K, classical, [], weights, timing)
    assert error(kept) > 10.0  # the larger consensus, whichever run found it
    assert set(timing) == {"guided", "select"}
    gated = stage(prior=0.1).decide(matches, K, K, classical, [], weights, {})
    assert gated.source.startswith("poselib") and gated.inliers.sum() >= classical["poselib"].inliers.sum() * 0.95
    chosen = stage(prior=0.1, min_support=0.0).decide(matches, K, K, classical, [], weights, {})
    assert chosen.source.startswith("guided") and error(chosen) < 1.0
    assert chosen.inliers[:80].mean() > 0.9 and chosen.inliers[80:].mean() < 0.1
    assert set(stage("both").classical(matches, K, K)) == {"poselib", "magsac"}
    # no weights (a regression head): every match counts fully, the classical pose stands
    assert stage(prior=0.1, min_support=0.0).decide(matches, K, K, classical, [], None, {}).source.startswith("poselib")


def test_the_candidates_the_floor_outvotes_follow_the_winner_as_runners_up_by_cost():
    """The gated decision above keeps PoseLib's wrong motion; the true motion that the run on
    the trusted matches proposed follows it as a runner-up (for the odometry's gates, where they
    refuse the winner as motion), with its own inliers, and every other candidate too, in the
    order of the stage's weighted cost."""
    from epigraph_vo.evaluation.metrics import dre_deg, dte_deg
    from epigraph_vo.geometry import mean_focal, normalize_points
    from epigraph_vo.geometry.refine import geman_mcclure
    from epigraph_vo.solvers.consensus import ConsensusStage, sampson_px

    matches, K, R, t = _two_motions(np.random.default_rng(4))
    weights = np.concatenate([np.full(80, 0.9), np.full(160, 0.05)])
    stage = ConsensusStage("both", 1.0, 0.999, 10000, prior=0.1, kernel_px=0.5, min_iterations=100,
                           min_support=1.0)
    classical = stage.classical(matches, K, K)
    decision = stage.decide(matches, K, K, classical, [], weights, {})
    assert not decision.source.startswith("guided")
    assert sorted(c.source for c, _ in decision.runners_up) == sorted({"poselib", "magsac", "guided"}
                                                                      - {decision.source.split("+")[0]})
    guided, inliers = next((c, inl) for c, inl in decision.runners_up if c.source == "guided")
    assert max(float(dre_deg(R, guided.R)), float(dte_deg(t, guided.t))) < 1.0
    assert inliers.shape == (len(matches),) and inliers[:80].mean() > 0.9 and inliers[80:].mean() < 0.1
    x1, x2, focal = normalize_points(matches.kpts0, K), normalize_points(matches.kpts1, K), mean_focal(K, K)
    w = 0.1 + 0.9 * weights
    costs = [geman_mcclure(sampson_px(c.R, c.t, x1, x2, focal), w, 0.25) for c, _ in decision.runners_up]
    assert costs == sorted(costs)


def test_plus_magsac_is_not_a_head_and_consensus_suffixes_resolve(tmp_path):
    with pytest.raises(NetworkSolverError, match="'\\+magsac' is not a head"):
        resolve_model("gcn3gat/nullspace+magsac")
    assert split_consensus("gcn3gat/nullspace@none") == ("gcn3gat/nullspace", "none")
    assert split_consensus("gcn3gat/nullspace") == ("gcn3gat/nullspace", None)
    with pytest.raises(NetworkSolverError, match="unknown consensus 'ransac'"):
        split_consensus("gcn3gat/nullspace@ransac")
    names = benchmark_models("poselib")
    assert "gcn3gat/nullspace@none" in names and "gcn3gat/nullspace@poselib" in names
    assert "gcn3gat/regression@none" in names and "gcn3gat/regression@poselib" not in names
    solver = network_solver(f"{untrained(tmp_path)}/nullspace@magsac")
    assert solver.consensus == "magsac" and solver.model_name.endswith("/nullspace@magsac")


def test_a_sideways_consensus_gives_way_to_the_cars_arc_where_the_arc_explains_enough():
    """The larger wrong motion above moves the camera sideways: no car does. With the car's arc
    on (``odometry.max_arc_deviation_deg`` 20) the stage looks for a pose on the arc, the arc's
    own one-yaw consensus among the candidates, and takes it where it explains at least
    ``arc_min_support`` of the winner's inliers (80 of 160 here): the true motion, with no
    network weights at all; the winner it displaced comes with it, for a caller that has more to
    go on. At a share above that, or with the arc off (90), the floor stands, and the arc's pose
    follows it as a runner-up."""
    from epigraph_vo.evaluation.metrics import dre_deg, dte_deg
    from epigraph_vo.solvers.consensus import ConsensusStage

    def stage(arc_deg, share):
        return ConsensusStage("poselib", 1.0, 0.999, 10000, prior=1.0, kernel_px=0.5, min_iterations=100,
                              min_support=1.0, arc_deviation_deg=arc_deg, arc_min_support=share)

    matches, K, R, t = _two_motions(np.random.default_rng(4))
    error = lambda d: max(float(dre_deg(R, d.R)), float(dte_deg(t, d.t)))  # noqa: E731
    classical = stage(20.0, 0.3).classical(matches, K, K)
    timing: dict = {}
    arc = stage(20.0, 0.3).decide(matches, K, K, classical, [], None, timing)
    assert arc.source.endswith("on the arc") and error(arc) < 1.0, (arc.source, error(arc))
    assert arc.inliers[:80].mean() > 0.9 and arc.inliers[80:].mean() < 0.1
    assert "arc" in timing
    assert [c.source for c, _ in arc.runners_up] == ["poselib"]  # the sideways floor
    # the odometry tracks with the winner it displaced, the arc's pose its first runner-up
    assert arc.displaced.source.startswith("poselib") and error(arc.displaced) > 10.0
    first, inliers = arc.displaced.runners_up[0]
    assert first.source == "arc" and np.array_equal(inliers, arc.inliers)
    for arc_deg, share in ((20.0, 0.6), (90.0, 0.3)):
        kept = stage(arc_deg, share).decide(matches, K, K, classical, [], None, {})
        assert kept.source.startswith("poselib") and error(kept) > 10.0
    held = stage(20.0, 0.6).decide(matches, K, K, classical, [], None, {})
    arc_pose = next(c for c, _ in held.runners_up if c.source == "arc")
    assert max(float(dre_deg(R, arc_pose.R)), float(dte_deg(t, arc_pose.t))) < 1.0
