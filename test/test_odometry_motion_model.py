"""The motion-model pose: the predicted motion refined on the matches guided by it."""
import numpy as np

from epigraph_vo.geometry import invert, make_pose, so3_exp, so3_log
from epigraph_vo.matching.base import Matches
from epigraph_vo.odometry.motion_model import point_map, pose_from_prediction
from epigraph_vo.solvers.base import PoseEstimate

K = np.array([[350.0, 0, 320], [0, 350.0, 96], [0, 0, 1]])


def _pixels(X: np.ndarray, T_cam: np.ndarray) -> np.ndarray:
    Xc = X @ invert(T_cam)[:3, :3].T + invert(T_cam)[:3, 3]
    uv = (Xc / Xc[:, 2:3]) @ K.T
    return uv[:, :2]


def test_point_map_inverts_the_pose_estimates_relative_pose():
    R, t = so3_exp([0.02, -0.3, 0.01]), np.array([0.1, -0.05, 0.99])
    t /= np.linalg.norm(t)
    R2, t2 = point_map(PoseEstimate(R=R, t=t, inliers=np.ones(1, bool), scale=7.0).T_rel)
    assert np.allclose(R2, R) and np.allclose(t2, t)


def test_a_highway_step_of_few_far_inliers_is_refined_from_the_prediction_keeping_its_sign():
    """30 m along a straight road, 25 true matches 20-120 m ahead with 0.5 px of noise, and 40
    wrong ones within 8 px of the predicted epipolar lines (what the guided search keeps). From
    a prediction 1.5 deg of yaw and 3 deg of direction off, the refinement reaches the minimum
    it reaches from the true pose (the data's own, 0.2 deg from the truth), the camera still
    moves forwards, and the true matches are its inliers."""
    rng = np.random.default_rng(5)
    X = np.column_stack([rng.uniform(-12, 12, 65), rng.uniform(-4, 1.6, 65), rng.uniform(50, 150, 65)])
    truth = make_pose(so3_exp([0, np.radians(0.5), 0]), [0.3, 0.0, 30.0])  # camera 2 in camera 1
    a = _pixels(X, np.eye(4))
    b = _pixels(X, truth) + rng.normal(0, 0.5, (65, 2))
    b[25:] += rng.uniform(-8, 8, (40, 2)) * np.array([1.0, 0.3])  # wrong, but near their lines
    keep = (b[:, 0] > 0) & (b[:, 0] < 640) & (b[:, 1] > 0) & (b[:, 1] < 192)
    matches = Matches(a[keep].astype(np.float32), b[keep].astype(np.float32), np.ones(int(keep.sum()), np.float32))
    prediction = make_pose(so3_exp([0, np.radians(2.0), 0]), [0.3 + 30 * np.tan(np.radians(3)), 0, 30.0])

    est = pose_from_prediction(matches, K, K, prediction, threshold_px=1.0)

    R_true, t_true = point_map(truth)
    R_pred, _ = point_map(prediction)
    error = lambda R: np.degrees(np.linalg.norm(so3_log(R.T @ R_true)))  # noqa: E731
    assert error(R_pred) > 1.4 and error(est.R) < 0.3
    from_truth = pose_from_prediction(matches, K, K, truth, threshold_px=1.0)
    assert np.degrees(np.linalg.norm(so3_log(est.R.T @ from_truth.R))) < 0.02
    centre = -est.R.T @ est.t
    assert centre[2] > 0.99  # forwards, along the road
    assert np.degrees(np.arccos(centre @ (-R_true.T @ t_true))) < 1.0
    true = np.arange(int(keep.sum())) < int(keep[:25].sum())
    assert est.inliers[true].mean() >= 0.9
