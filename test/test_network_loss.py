"""Each term of the network's loss against values worked out by hand."""
import math

import pytest
import torch

from epigraph_vo.geometry import torch_ops
from epigraph_vo.network import loss as L


def t(*rows):
    """A float64 tensor: ``t([1, 2])`` is ``[2]``, ``t(1.0, 2.0)`` too, ``t([..], [..])`` is ``[2, n]``."""
    return torch.tensor(rows[0] if len(rows) == 1 else rows, dtype=torch.float64)


def rot_y(angle):
    c, s = math.cos(angle), math.sin(angle)
    return t([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def test_quaternion_loss_aligns_the_sign():
    # q - q_gt = (-0.6, 1.8, 0, 0): sqrt(3.6); q + q_gt = (0.6, 0.2, 0, 0): sqrt(0.4), the smaller
    q, q_gt = t([0.0, 1.0, 0.0, 0.0]), t([0.6, -0.8, 0.0, 0.0])
    assert L.quaternion_loss(q, q_gt).item() == pytest.approx(math.sqrt(0.4))
    # q and -q are the same rotation: no loss
    assert L.quaternion_loss(-q_gt, q_gt).item() == pytest.approx(0.0)
    # 90 degrees apart in quaternion space: both signs give sqrt(2)
    assert L.quaternion_loss(t([1.0, 0, 0, 0]), t([0.0, 1, 0, 0])).item() == pytest.approx(math.sqrt(2))


def test_translation_direction_and_scale():
    # (0, 0, 1) against (1, 0, 0): |(-1, 0, 1)| = sqrt(2); the magnitudes do not matter
    assert L.translation_direction_loss(t([0.0, 0, 2]), t([3.0, 0, 0])).item() == pytest.approx(math.sqrt(2))
    assert L.translation_direction_loss(t([0.0, 0, 5]), t([0.0, 0, 1])).item() == pytest.approx(0.0)
    # |(3, 4, 0)| = 5 against |(0, 0, 2)| = 2: 3 metres
    assert L.translation_scale_loss(t([3.0, 4, 0]), t([0.0, 0, 2])).item() == pytest.approx(3.0)


def test_essential_loss_up_to_sign():
    # R = I, t = (0, 0, 1): E = [[0, -1, 0], [1, 0, 0], [0, 0, 0]], |E|_F = sqrt(2)
    E = torch_ops.essential_from_Rt(torch.eye(3, dtype=torch.float64)[None], t([0.0, 0, 1]))
    assert torch.equal(E[0], t([0.0, -1, 0], [1.0, 0, 0], [0.0, 0, 0]))
    assert L.essential_loss(E, -E).item() == pytest.approx(2 * math.sqrt(2))
    assert L.essential_loss(E, -E, up_to_sign=True).item() == pytest.approx(0.0)
    # one entry off by 0.5 (either sign of the target): 0.5
    E2 = E.clone()
    E2[0, 2, 2] = 0.5
    assert L.essential_loss(E2, -E, up_to_sign=True).item() == pytest.approx(0.5)


def test_singular_value_loss():
    # diag(3, 2, 1): (3 - 2)^2 + 1^2 = 2; an essential matrix at any scale: 0
    assert L.singular_value_loss(torch.diag(t(3.0, 2.0, 1.0))[None]).item() == pytest.approx(2.0)
    E = 5.0 * torch_ops.essential_from_Rt(rot_y(0.3)[None], t([0.2, 0.1, 1.0]))
    s = torch.linalg.svdvals(E)[0]
    assert L.singular_value_loss(E / s[0]).item() == pytest.approx(0.0, abs=1e-20)


def test_yaw_loss_is_wrapped():
    assert L.yaw(rot_y(0.3)[None]).item() == pytest.approx(0.3)
    assert L.yaw_loss(rot_y(0.3)[None], rot_y(-0.2)[None]).item() == pytest.approx(0.5)
    # 3.0 and -3.0 rad are 2 pi - 6 = 0.2832 rad apart, not 6
    assert L.yaw_loss(rot_y(3.0)[None], rot_y(-3.0)[None]).item() == pytest.approx(2 * math.pi - 6.0)


def test_inlier_loss_is_a_per_graph_mean():
    # graph 0: logits (0, 0) with labels (1, 0): ln 2 each; graph 1: logit ln 3, label 1:
    # -ln(sigmoid(ln 3)) = -ln(3/4) = ln(4/3)
    logits = t(0.0, 0.0, math.log(3.0))
    labels = t(1.0, 0.0, 1.0)
    batch = torch.tensor([0, 0, 1])
    got = L.inlier_loss(logits, labels, batch, 2)
    torch.testing.assert_close(got, t(math.log(2.0), math.log(4.0 / 3.0)))


def test_pose_loss_weights_the_terms():
    """The regression total: lambda_P (L_q + L_td + L_ts) + lambda_F L_F + lambda_SVD 0 + lambda_psi L_yaw."""
    R = rot_y(0.5)[None]
    q = torch.tensor([[math.cos(0.25), 0.0, math.sin(0.25), 0.0]], dtype=torch.float64)
    torch.testing.assert_close(torch_ops.quat_to_rot(q), R)
    q_gt = t([1.0, 0, 0, 0])[None]
    t_pred, t_gt = t([0.0, 0, 2])[None], t([0.0, 0, 1])[None]
    E = torch_ops.essential_from_Rt(R, t([0.0, 0, 1])[None])
    out = {"q": q, "t": t_pred, "E": E}
    loss_fn = L.PoseLoss(lambda_pose=2.0, lambda_F=3.0, lambda_svd=5.0, lambda_yaw=7.0,
                         lambda_inlier=11.0)
    total, terms = loss_fn(out, q_gt, t_gt)
    # L_q = |q - q_gt| = sqrt((cos .25 - 1)^2 + sin^2 .25) = 2 sin(0.125); L_td = 0; L_ts = 1
    lq = 2 * math.sin(0.125)
    # E - E_gt = [e_z]x (R_y(0.5) - I), and [e_z]x R_y(a) = [[0, -1, 0], [c, 0, s], [0, 0, 0]]:
    # the difference is (c - 1, 0, s) in the middle row
    lf = math.sqrt((math.cos(0.5) - 1) ** 2 + math.sin(0.5) ** 2)
    assert terms["q"] == pytest.approx(lq)
    assert terms["t_dir"] == pytest.approx(0.0)
    assert terms["t_scale"] == pytest.approx(1.0)
    assert terms["E"] == pytest.approx(lf)
    assert terms["svd"] == pytest.approx(0.0, abs=1e-12)
    assert terms["yaw"] == pytest.approx(0.5)
    assert total.item() == pytest.approx(2.0 * (lq + 1.0) + 3.0 * lf + 7.0 * 0.5)


def test_pose_loss_adds_the_nullspace_terms():
    """Nullspace passes are averaged: here one pass equal to -E_gt (no E loss, no SVD loss)
    and one with E_gt plus 0.5 in a corner; BCE of zero logits is ln 2."""
    q_gt, t_gt = t([1.0, 0, 0, 0])[None], t([0.0, 0, 1])[None]
    E_gt = L.essential_target(q_gt, t_gt)
    E_off = E_gt.clone()
    E_off[0, 2, 2] = 0.5
    out = {"q": q_gt, "t": t_gt, "E": E_gt, "E_iters": [-E_gt, E_off],
           "logit_iters": [torch.zeros(4, dtype=torch.float64)] * 2}
    loss_fn = L.PoseLoss(1.0, lambda_F=2.0, lambda_svd=0.0, lambda_yaw=1.0, lambda_inlier=3.0)
    labels = t(1.0, 0.0, 1.0, 0.0)
    total, terms = loss_fn(out, q_gt, t_gt, labels, torch.zeros(4, dtype=torch.long))
    assert terms["E_ns"] == pytest.approx(0.5)  # the last pass
    assert terms["inlier"] == pytest.approx(math.log(2.0))
    assert total.item() == pytest.approx(2.0 * (0.0 + 0.5) / 2 + 3.0 * math.log(2.0))
