"""Torch twins agree with the numpy geometry core, and gradients stay finite."""
import numpy as np
import pytest
import torch

from epigraph_vo.geometry import essential_from_relative_pose, quat_to_rot, rot_to_quat, sampson_distance, skew
from epigraph_vo.geometry import torch_ops as T
from test_geometry import random_rotation, same_up_to_scale, two_view_scene


def test_quat_skew_essential_and_sampson_match_numpy():
    rng = np.random.default_rng(10)
    q = np.stack([rot_to_quat(random_rotation(rng)) for _ in range(5)])
    np.testing.assert_allclose(T.quat_to_rot(torch.tensor(q)).numpy(), quat_to_rot(q), atol=1e-12)
    np.testing.assert_allclose(T.canonical_quat(torch.tensor(-q)).numpy(), q, atol=1e-12)
    v = rng.normal(size=(5, 3))
    np.testing.assert_allclose(T.skew(torch.tensor(v)).numpy(), skew(v), atol=1e-12)
    T_rel, x1, x2 = two_view_scene(rng)
    x2 = x2 + np.column_stack([rng.normal(scale=1e-3, size=(len(x2), 2)), np.zeros(len(x2))])
    E = essential_from_relative_pose(T_rel)
    d_t = T.sampson_distance(torch.tensor(E)[None], torch.tensor(x1)[None], torch.tensor(x2)[None])
    np.testing.assert_allclose(d_t[0].numpy(), sampson_distance(E, x1, x2), rtol=1e-10)


def test_weighted_eight_point_matches_numpy_and_ignores_zero_weights():
    rng = np.random.default_rng(11)
    T_rel, x1, x2 = two_view_scene(rng, n=120)
    n = len(x1)
    bad = rng.permutation(n)[: n // 2]
    x2[bad, :2] = rng.uniform(-0.5, 0.5, size=(len(bad), 2))
    w = np.ones(n)
    w[bad] = 0.0
    E = T.weighted_eight_point(torch.tensor(x1)[None], torch.tensor(x2)[None], torch.tensor(w)[None])
    assert np.isclose(E[0].norm().item(), np.sqrt(2))
    E_proj = T.project_to_essential(E)[0].numpy()
    assert same_up_to_scale(E_proj, essential_from_relative_pose(T_rel)) < 1e-6


@pytest.mark.parametrize("noise", [0.0, 1e-3])
def test_weighted_eight_point_gradients_are_finite(noise):
    """Noiseless data make the smallest eigenvalues of A^T W A nearly equal: the guarded eigh
    backward must keep the gradient finite there."""
    rng = np.random.default_rng(12)
    _, x1, x2 = two_view_scene(rng, n=60)
    x2[:, :2] += rng.normal(scale=noise, size=(len(x2), 2))
    logits = torch.zeros(1, len(x1), dtype=torch.float64, requires_grad=True)
    E = T.weighted_eight_point(torch.tensor(x1)[None], torch.tensor(x2)[None], torch.sigmoid(logits))
    s = torch.linalg.svdvals(E)
    loss = (s[:, 0] - s[:, 1]) ** 2 + s[:, 2] ** 2 + E.abs().sum()
    loss.backward()
    assert torch.isfinite(logits.grad).all()
