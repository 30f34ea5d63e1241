"""OpenCV RANSAC and MAGSAC++ behind the solver interface, on simulated matches with ground truth."""
import numpy as np
import pytest

from epigraph_vo.config import Config, SimulatorConfig
from epigraph_vo.data.simulator import make_simulator
from epigraph_vo.geometry import rotation_angle_deg
from epigraph_vo.matching import Matches
from epigraph_vo.solvers import METHODS, SolverError, make_solver
from epigraph_vo.solvers.classical import MagsacSolver, PoselibSolver, RansacSolver


@pytest.fixture(scope="module")
def sample():
    sim = make_simulator(SimulatorConfig(n_matches=800, outlier_min=0.4, outlier_max=0.4))
    return sim.pair(seed=3, index=0)


def errors_deg(est, s):
    dre = rotation_angle_deg(est.R.T @ s.R)
    dte = np.degrees(np.arccos(np.clip(est.t @ s.t_dir, -1.0, 1.0)))
    return dre, dte


def matches_of(s) -> Matches:
    return Matches(s.kpts0, s.kpts1, s.conf)


@pytest.mark.parametrize("method", ["ransac", "magsac", "poselib"])
def test_classical_solvers_recover_the_true_pose(sample, method):
    est = make_solver(Config(), method).solve(matches_of(sample), sample.K0, sample.K1)
    assert est.ok and est.n_nodes == 0 and est.scale is None
    dre, dte = errors_deg(est, sample)
    assert dre < 0.5 and dte < 3.0, (dre, dte)
    assert abs(np.linalg.norm(est.t) - 1) < 1e-9
    assert est.inliers.shape == (len(sample),)
    assert (est.inliers & sample.inlier).sum() > 0.8 * est.inliers.sum()
    assert est.timing_ms["solver"] > 0
    # T_rel is the pose of camera 2 in camera 1
    np.testing.assert_allclose(est.T_rel[:3, 3] / np.linalg.norm(est.T_rel[:3, 3]),
                               sample.T_rel[:3, 3] / sample.scale, atol=0.06)


@pytest.mark.parametrize("method", ["ransac", "magsac", "poselib"])
def test_K_sliced_from_a_projection_matrix_gives_the_same_pose(sample, method):
    """KITTI's calib.txt gives P = K [I | t]; ``P[:, :3]`` is a strided view, which OpenCV read
    as another matrix (every pair: "no essential matrix") until the solvers copied it."""
    P0 = np.hstack([sample.K0, np.zeros((3, 1))])
    P1 = np.hstack([sample.K1, np.zeros((3, 1))])
    assert not P0[:, :3].flags["C_CONTIGUOUS"]
    solver = make_solver(Config(), method)
    viewed = solver.solve(matches_of(sample), P0[:, :3], P1[:, :3])
    assert viewed.ok, viewed.message
    assert rotation_angle_deg(viewed.R.T @ sample.R) < 0.5


def test_two_cameras_are_normalized_first(sample):
    K1 = sample.K1.copy()
    K1[:2] *= 0.5
    m = Matches(sample.kpts0, sample.kpts1 * 0.5, sample.conf)
    est = make_solver(Config(), "magsac").solve(m, sample.K0, K1)
    dre, dte = errors_deg(est, sample)
    # OpenCV on normalized points (K = I) lands a little off the pixel path's direction here
    assert est.ok and dre < 0.5 and dte < 5.0, (dre, dte)


@pytest.mark.parametrize("name", ["ransac", "magsac", "poselib"])
def test_degenerate_input_fails_without_raising(sample, name):
    solver = make_solver(Config(), name)
    few = matches_of(sample).subset(np.arange(4))
    assert not solver.solve(few, sample.K0, sample.K1).ok
    bad = Matches(sample.kpts0.copy(), sample.kpts1.copy(), sample.conf)  # the fixture stays clean
    bad.kpts1[0, 0] = np.nan
    est = solver.solve(bad, sample.K0, sample.K1)
    assert not est.ok and "non-finite" in est.message
    same = Matches(np.tile([[100.0, 50.0]], (20, 1)), np.tile([[101.0, 50.0]], (20, 1)), np.ones(20))
    est = solver.solve(same, sample.K0, sample.K1)
    assert not est.ok and est.inliers.shape == (20,) and "solver" in est.timing_ms


def test_the_factory_builds_each_method_with_the_solver_section():
    from epigraph_vo.config import from_dict
    assert set(METHODS) == set(Config().solver.__dataclass_fields__["method"].metadata["rules"]["choices"])
    with pytest.raises(SolverError, match="unknown solver.method 'lmeds'"):
        make_solver(Config(), "lmeds")
    strict = from_dict({"solver.threshold_px": 0.5, "solver.confidence": 0.99})
    for name, cls in (("ransac", RansacSolver), ("magsac", MagsacSolver), ("poselib", PoselibSolver)):
        solver = make_solver(strict, name)
        assert isinstance(solver, cls) and (solver.threshold_px, solver.confidence) == (0.5, 0.99)
    assert Config().solver.method == "network"  # the default since the network weights ship


def test_poselib_recovers_the_true_pose(sample):
    solver = make_solver(Config(), "poselib")
    assert isinstance(solver, PoselibSolver) and solver.max_iterations == 10000
    est = solver.solve(matches_of(sample), sample.K0, sample.K1)
    assert est.ok and est.scale is None and est.inliers.shape == (len(sample),)
    dre, dte = errors_deg(est, sample)
    assert dre < 0.5 and dte < 3.0, (dre, dte)
    assert (est.inliers & sample.inlier).sum() > 0.8 * est.inliers.sum()


def test_poselib_takes_two_cameras_as_they_are(sample):
    K1 = sample.K1.copy()
    K1[:2] *= 0.5
    m = Matches(sample.kpts0, sample.kpts1 * 0.5, sample.conf)
    est = make_solver(Config(), "poselib").solve(m, sample.K0, K1)
    assert est.ok and max(errors_deg(est, sample)) < 3.0


class _BrokenFivePoint(RansacSolver):
    """OpenCV RANSAC whose every solve meets a real cv2.error, as solvePoly's assertion does."""

    calls = 0

    def _solve(self, matches, K0, K1):
        import cv2
        self.calls += 1
        cv2.solvePoly(np.zeros((1, 0)))  # raises OpenCV's own solvePoly assertion


def test_an_opencv_error_is_retried_then_falls_back_to_poselib(sample):
    solver = _BrokenFivePoint(1.0, 0.999, 10000)
    est = solver.solve(matches_of(sample), sample.K0, sample.K1)
    assert solver.calls == 3
    assert est.ok and "PoseLib" in est.message and max(errors_deg(est, sample)) < 3.0
