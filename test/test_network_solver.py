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
from epigraph_vo.network.solver import (HEAD_NAMES as HEADS, NetworkSolver, NetworkSolverError,
                                        available_models, resolve_model)
from epigraph_vo.solvers import make_solver

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def pair():
    return make_simulator(SimulatorConfig(n_matches=300)).pair(1234, 0, outlier_ratio=0.3)


def untrained(tmp_path, head="nullspace", graph=None):
    cfg = NetworkConfig(hidden=16, head=head, reweight_iterations=1)
    path = tmp_path / f"tiny_{head}.pt"
    train = {"graph": graph or {"tau": 1.0}}
    save_checkpoint(path, build_network(cfg), cfg, train=train)
    return path


def test_solve_gives_a_pose_with_timings_and_inliers(tmp_path, pair):
    solver = NetworkSolver(model=f"{untrained(tmp_path)}/nullspace")
    assert solver.graph_cfg.tau == 1.0  # the checkpoint's own graph settings
    est = solver.solve(pair.matches, pair.K0, pair.K1)
    assert est.ok, est.message
    np.testing.assert_allclose(est.R @ est.R.T, np.eye(3), atol=1e-9)
    assert np.linalg.norm(est.t) == pytest.approx(1.0)
    assert est.scale is not None and est.scale > 0
    assert est.inliers.shape == (len(pair),) and est.inliers.sum() >= 8
    assert est.n_nodes == len(pair)  # tau = 1 keeps every match
    assert set(est.timing_ms) == {"graph", "network", "pose", "refine"}
    unrefined = NetworkSolver(model=f"{untrained(tmp_path)}/nullspace", refine_kernel_px=0)
    assert set(unrefined.solve(pair.matches, pair.K0, pair.K1).timing_ms) == {
        "graph", "network", "pose"}
    regression = NetworkSolver(model=f"{untrained(tmp_path)}/regression")
    assert regression.solve(pair.matches, pair.K0, pair.K1).inliers.all()
    finished = NetworkSolver(model=f"{untrained(tmp_path)}/nullspace+magsac")
    est = finished.solve(pair.matches, pair.K0, pair.K1)
    assert est.ok and "magsac" in est.timing_ms and est.scale is not None


def test_bad_input_is_a_failure_not_an_exception(tmp_path, pair):
    solver = NetworkSolver(model=str(untrained(tmp_path)))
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


@pytest.mark.parametrize("model", ["", "gcn3gat/nullspace"])
def test_shipped_models_solve_easy_pairs(model):
    """Shipped weights (the default, and a pure nullspace head) on fresh simulated pairs (a seed
    never trained on), 30% outliers: the median max(DRE, DTE) of 6 pairs is a few degrees."""
    from epigraph_vo.evaluation.metrics import dre_deg, dte_deg
    archs = ("gat2gcn", "gcn3gat", "gin_sumpool", "crossgraph")
    assert {f"{a}/{h}" for a in archs for h in HEADS} == set(available_models())
    solver = NetworkSolver(model=model)
    sim = make_simulator(SimulatorConfig(n_matches=1000))
    errors = []
    for i in range(6):
        p = sim.pair(5151, i, outlier_ratio=0.3)
        est = solver.solve(p.matches, p.K0, p.K1)
        assert est.ok and 0.2 < est.scale < 5.0  # metres: the simulator drives 0.5-2 m a frame
        errors.append(max(float(dre_deg(p.R, est.R)), float(dte_deg(p.t, est.t))))
    assert np.median(errors) < 5.0, errors


def test_the_refinement_lifts_the_nullspace_head_past_its_eight_point_solve():
    """On clean car-like pairs the weighted eight-point solve is biased (short forward baselines);
    the Sampson refinement of the same weights removes the bias."""
    from epigraph_vo.evaluation.metrics import dre_deg, dte_deg
    sim = make_simulator(SimulatorConfig(n_matches=1000))
    pairs = [sim.pair(5252, i, outlier_ratio=0.0) for i in range(8)]
    medians = {}
    for kernel in (0.0, 0.5):
        solver = NetworkSolver(model="gcn3gat/nullspace", refine_kernel_px=kernel)
        errors = []
        for p in pairs:
            est = solver.solve(p.matches, p.K0, p.K1)
            errors.append(max(float(dre_deg(p.R, est.R)), float(dte_deg(p.t, est.t))))
        medians[kernel] = float(np.median(errors))
    assert medians[0.5] < 0.5 < medians[0.0], medians


def test_the_network_weights_veto_a_wrong_magsac_consensus(tmp_path):
    """nullspace+magsac: where the kept matches hold a larger coherent wrong motion (repeated
    structure), MAGSAC++ picks it; the network's weights (high on the true matches) explain
    that pose far worse than the network's own, so the network's refined pose stands."""
    from epigraph_vo.evaluation.metrics import dre_deg, dte_deg
    from epigraph_vo.network.pose import HeadPose
    from epigraph_vo.geometry import invert, make_pose, so3_exp
    from epigraph_vo.network.solver import WeightedProblem
    from epigraph_vo.solvers.base import PoseEstimate

    rng = np.random.default_rng(4)
    K = np.array([[370.0, 0, 320], [0, 370.0, 96], [0, 0, 1]])

    def project(T_rel, n):
        X1 = np.column_stack([rng.uniform(-10, 10, n), rng.uniform(-2, 1.5, n), rng.uniform(5, 40, n)])
        T = invert(T_rel)
        X2 = X1 @ T[:3, :3].T + T[:3, 3]
        p1, p2 = X1 @ K.T, X2 @ K.T
        return p1[:, :2] / p1[:, 2:], p2[:, :2] / p2[:, 2:] + rng.normal(size=(n, 2)) * 0.3

    true_T = make_pose(so3_exp([0.0, 0.02, 0.0]), np.array([0.0, 0.0, 1.0]))
    wrong_T = make_pose(so3_exp([0.0, -0.15, 0.0]), np.array([0.8, 0.0, 0.6]))
    a0, a1 = project(true_T, 80)
    b0, b1 = project(wrong_T, 160)
    matches = Matches(np.vstack([a0, b0]), np.vstack([a1, b1]), np.ones(240))
    weights = np.concatenate([np.ones(80), np.full(160, 0.02)])
    from epigraph_vo.geometry import normalize_points
    x1, x2 = normalize_points(matches.kpts0, K), normalize_points(matches.kpts1, K)
    T = invert(true_T)
    R, t = T[:3, :3], T[:3, 3] / np.linalg.norm(T[:3, 3])
    network_pose = PoseEstimate(R=R, t=t, inliers=np.ones(240, dtype=bool), scale=1.0)
    head_pose = HeadPose(R, t, 1.0, np.ones(240, dtype=bool))
    problem = WeightedProblem(head_pose, [(R, t)], x1, x2, weights, 0.5 / 370.0)
    solver = NetworkSolver(model=f"{untrained(tmp_path)}/nullspace+magsac")
    unchecked = solver._finish(PoseEstimate(**vars(network_pose)), matches, K, K)
    checked = solver._finish(PoseEstimate(**vars(network_pose)), matches, K, K, problem)
    error = lambda est: max(float(dre_deg(R, est.R)), float(dte_deg(t, est.t)))  # noqa: E731
    assert error(unchecked) > 10.0  # MAGSAC++ took the 160
    assert "vetoed" in checked.message and "refine" in checked.timing_ms
    assert error(checked) < 1.5
