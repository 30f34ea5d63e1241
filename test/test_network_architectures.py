"""Every architecture with both heads: output shapes and conventions, batching, and finite
gradients through the nullspace head's weighted eight-point (also near degeneracy)."""
import numpy as np
import pytest
import torch
from torch_geometric.data import Batch, Data

from epigraph_vo.geometry import essential_from_relative_pose, make_pose, so3_exp
from epigraph_vo.geometry import torch_ops
from epigraph_vo.graph import knn_edges
from epigraph_vo.network.architectures import ARCHITECTURES, make_backbone
from epigraph_vo.network.model import HEADS, PoseNetwork

torch.set_num_threads(1)


def scene_graph(rng, n=60, outliers=0.3, noise=1e-3):
    """A random two-view scene as a graph: ``x = [x1_hat; x2_hat]``, k-NN edges in image 1."""
    T_rel = make_pose(so3_exp(rng.normal(scale=0.05, size=3)), np.array([0.1, 0.0, 1.0]))
    X1 = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-1, 1, n), rng.uniform(4, 20, n)])
    inv = np.linalg.inv(T_rel)
    X2 = X1 @ inv[:3, :3].T + inv[:3, 3]
    x1, x2 = X1 / X1[:, 2:3], X2 / X2[:, 2:3]
    x2[:, :2] += rng.normal(scale=noise, size=(n, 2))
    bad = rng.random(n) < outliers
    x2[bad, :2] = rng.uniform(-0.5, 0.5, size=(bad.sum(), 2))
    x = torch.tensor(np.hstack([x1, x2]), dtype=torch.float32)
    edge_index, edge_weight = knn_edges(x[:, :2], 6)
    return Data(x=x, edge_index=edge_index, edge_weight=edge_weight), T_rel


@pytest.mark.parametrize("architecture", sorted(ARCHITECTURES))
@pytest.mark.parametrize("head", HEADS)
def test_shapes_and_conventions(architecture, head):
    rng = np.random.default_rng(0)
    graphs = [scene_graph(rng, n)[0] for n in (40, 75)]
    model = PoseNetwork(architecture, head, hidden=32).eval()
    with torch.no_grad():
        out = model(Batch.from_data_list(graphs))
    assert out["q"].shape == (2, 4) and out["t"].shape == (2, 3) and out["E"].shape == (2, 3, 3)
    torch.testing.assert_close(out["q"].norm(dim=-1), torch.ones(2))
    assert (out["q"][:, 0] >= 0).all()
    t_dir = out["t"] / out["t"].norm(dim=-1, keepdim=True)
    torch.testing.assert_close(out["E"], torch_ops.skew(t_dir) @ torch_ops.quat_to_rot(out["q"]))
    if head == "nullspace":
        assert len(out["E_iters"]) == 1 + 3 and out["weights"].shape == (115,)
        for E in out["E_iters"]:
            assert E.shape == (2, 3, 3)
            torch.testing.assert_close(E.flatten(1).norm(dim=-1), torch.full((2,), 2 ** 0.5))
        assert ((out["weights"] > 0) & (out["weights"] < 1)).all()
    else:
        assert "E_iters" not in out


@pytest.mark.parametrize("architecture", sorted(ARCHITECTURES))
def test_a_batch_gives_what_each_graph_gives_alone(architecture):
    rng = np.random.default_rng(1)
    graphs = [scene_graph(rng, n)[0] for n in (30, 50, 44)]
    model = PoseNetwork(architecture, "nullspace", hidden=32).eval()
    with torch.no_grad():
        together = model(Batch.from_data_list(graphs))
        for i, g in enumerate(graphs):
            alone = model(Batch.from_data_list([g]))
            torch.testing.assert_close(alone["q"][0], together["q"][i], atol=1e-5, rtol=1e-4)
            torch.testing.assert_close(alone["t"][0], together["t"][i], atol=1e-5, rtol=1e-4)
            E_a, E_b = alone["E_iters"][-1][0], together["E_iters"][-1][i]
            assert min((E_a - E_b).norm(), (E_a + E_b).norm()) < 1e-3


@pytest.mark.parametrize("architecture", sorted(ARCHITECTURES))
def test_gradients_are_finite_through_the_nullspace_head(architecture):
    rng = np.random.default_rng(2)
    data, T_rel = scene_graph(rng, 50)
    model = PoseNetwork(architecture, "nullspace", hidden=32)
    out = model(Batch.from_data_list([data]))
    E_gt = torch.tensor(essential_from_relative_pose(T_rel), dtype=torch.float32)[None]
    loss = sum(torch.minimum((E - E_gt).norm(), (E + E_gt).norm()) for E in out["E_iters"])
    (loss + out["q"].sum() + out["t"].sum()).backward()  # every parameter takes part (DDP needs it)
    grads = [p.grad for p in model.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    assert sum(g.abs().sum() for g in grads) > 0


def test_gradients_stay_finite_near_degeneracy():
    """Noiseless, outlier-free points and only 9 nodes: A^T W A has (nearly) repeated small
    eigenvalues, where an unguarded eigh backward divides by zero."""
    rng = np.random.default_rng(3)
    data, T_rel = scene_graph(rng, 9, outliers=0.0, noise=0.0)
    model = PoseNetwork("gcn3gat", "nullspace", hidden=32).double()
    data.x, data.edge_weight = data.x.double(), data.edge_weight.double()
    out = model(Batch.from_data_list([data]))
    s = torch.linalg.svdvals(out["E_iters"][-1])
    loss = (s[:, 0] - s[:, 1]) ** 2 + s[:, 2] ** 2 + out["E_iters"][0].abs().sum()
    loss.backward()
    assert all(torch.isfinite(p.grad).all() for p in model.parameters() if p.grad is not None)


def test_unknown_names_and_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="unknown architecture 'gnn'.*gcn3gat"):
        make_backbone("gnn", 6, 32, 4, 8)
    with pytest.raises(ValueError, match="unknown head"):
        PoseNetwork("gcn3gat", "direct")
    data, _ = scene_graph(np.random.default_rng(4), 20)
    with pytest.raises(ValueError, match=r"data.x must be \[M, 9\]"):
        PoseNetwork("gcn3gat", "regression", in_features=9, hidden=32)(data)


def test_weights_are_small():
    """<= 5 MB per model: at hidden 64 the largest network has well under 1e5 parameters."""
    for architecture in ARCHITECTURES:
        n = sum(p.numel() for p in PoseNetwork(architecture, "nullspace").parameters())
        assert n * 4 < 5e6 / 10, (architecture, n)


def test_inference_fast_paths_give_the_training_numbers():
    """Without gradients GAT runs dense over the uniform k-NN in-degree and GCN on a sparse CSR
    matrix: the outputs must be those of PyG's layers (the path taken while training)."""
    rng = np.random.default_rng(5)
    batch = Batch.from_data_list([scene_graph(rng, n)[0] for n in (70, 90)])
    for architecture in ARCHITECTURES:
        model = PoseNetwork(architecture, "nullspace", hidden=32).eval()
        with torch.no_grad():
            fast = model(batch)
        with torch.enable_grad():
            slow = model(batch)
        for key in ("q", "t", "E", "weights"):
            torch.testing.assert_close(fast[key], slow[key].detach(), atol=1e-5, rtol=1e-4)


def test_fit_inputs_leave_the_position_to_the_graph_edges():
    """``inputs="fit"`` encodes only the columns after ``[x1_hat; x2_hat]``: moving the matches
    (their coordinates) leaves every node's encoding as it is, where ``residuals`` reads the
    image-1 position and changes."""
    from epigraph_vo.network.layers import NodeEncoder
    torch.manual_seed(0)
    x = torch.randn(30, 15)
    moved = x.clone()
    moved[:, :6] += torch.randn(30, 6)
    fit, residuals = NodeEncoder(15, 16, "fit").eval(), NodeEncoder(15, 16, "residuals").eval()
    with torch.no_grad():
        assert torch.equal(fit(x), fit(moved))
        assert not torch.allclose(residuals(x), residuals(moved))
    with pytest.raises(ValueError, match="in_features must be >= 6"):
        PoseNetwork("gcn3gat", "nullspace", in_features=6, inputs="fit")


def test_non_coordinate_inputs_need_the_residual_node_features():
    from epigraph_vo import config
    residual = {"node_features": "residuals", "e0_method": "poselib"}
    ok = config.from_dict({"network": {"inputs": "fit", "in_features": 15}, "graph": residual},
                          config.TrainConfig())
    assert ok.network.inputs == "fit"
    with pytest.raises(config.ConfigError, match="network.inputs: expected coordinates"):
        config.from_dict({"network": {"inputs": "fit", "in_features": 6},
                          "graph": {"node_features": "coordinates"}}, config.TrainConfig())
