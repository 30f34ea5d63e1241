"""k-NN edges of the epipolar graph against a brute-force numpy reference, and the variants."""
import numpy as np
import pytest

torch = pytest.importorskip("torch")

from epigraph_vo.graph.knn import GraphEdgeError, grid_knn, knn_edges, knn_indices  # noqa: E402


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def reference_knn(p: np.ndarray, k: int):
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(-1)
    np.fill_diagonal(d2, np.inf)
    idx = np.argsort(d2, axis=1, kind="stable")[:, :k]
    return idx, np.take_along_axis(d2, idx, 1)


def point_sets():
    rng = np.random.default_rng(0)
    yield "uniform", rng.random((1500, 2))
    yield "clustered", np.concatenate([0.5 + 0.002 * rng.normal(size=(800, 2)), rng.random((800, 2))])
    yield "wide", rng.random((1500, 2)) * [1.7, 0.5] - [0.85, 0.25]  # KITTI-like normalized extent
    yield "collinear", np.column_stack([rng.random(1200), np.zeros(1200)]) + 1e-6 * rng.normal(size=(1200, 2))


@pytest.mark.parametrize("name,points", list(point_sets()), ids=[n for n, _ in point_sets()])
def test_grid_knn_equals_brute_force(name, points):
    p = torch.from_numpy(points.astype(np.float32))
    idx, d2 = grid_knn(p, 6)
    ref_idx, ref_d2 = reference_knn(points.astype(np.float32).astype(np.float64), 6)
    # the same k-th distances everywhere; the same neighbour sets wherever distances are not tied
    np.testing.assert_allclose(d2.numpy(), ref_d2, rtol=1e-4, atol=1e-9)
    same = (np.sort(idx.numpy(), 1) == np.sort(ref_idx, 1)).all(1)
    assert same.mean() > 0.99
    assert np.all(np.diff(d2.numpy(), axis=1) >= 0)  # nearest first
    assert not (idx.numpy() == np.arange(len(points))[:, None]).any()


def test_small_sets_clip_k_and_use_every_other_node():
    p = torch.rand(4, 2)
    idx, _ = knn_indices(p, 6)
    assert idx.shape == (4, 3)
    assert all(set(row) == set(range(4)) - {i} for i, row in enumerate(idx.tolist()))
    ei, w = knn_edges(torch.rand(1, 2), 6)
    assert ei.shape == (2, 0) and w.shape == (0,)


def test_knn_edges_point_from_neighbour_to_centre():
    rng = np.random.default_rng(1)
    pts = rng.random((500, 2)).astype(np.float32)
    ei, w = knn_edges(torch.from_numpy(pts), k=6)
    assert ei.dtype == torch.long and w.dtype == torch.float32
    assert ei.shape == (2, 500 * 6) and torch.all(w == 1)
    ref_idx, _ = reference_knn(pts.astype(np.float64), 6)
    centre = ei[1].numpy().reshape(500, 6)
    assert np.all(centre == np.arange(500)[:, None])  # each centre's edges are contiguous
    np.testing.assert_array_equal(np.sort(ei[0].numpy().reshape(500, 6), 1), np.sort(ref_idx, 1))


def test_soft_edges_weigh_by_distance():
    p = torch.rand(300, 2)
    ei, w = knn_edges(p, k=6, variant="soft", sigma=0.05)
    d2 = (p[ei[0]] - p[ei[1]]).square().sum(1)
    torch.testing.assert_close(w, torch.exp(-d2 / (2 * 0.05 ** 2)), rtol=1e-4, atol=1e-6)
    assert torch.all((w > 0) & (w <= 1))


def test_mutual_edges_are_symmetric_and_a_subset_of_knn():
    p = torch.rand(400, 2)
    knn, _ = knn_edges(p, k=6)
    ei, _ = knn_edges(p, k=6, variant="mutual")
    pairs = set(map(tuple, ei.t().tolist()))
    assert 0 < len(pairs) < knn.shape[1]
    assert all((i, j) in pairs for j, i in pairs)
    assert pairs <= set(map(tuple, knn.t().tolist()))


def test_radius_edges_are_all_pairs_within_the_radius():
    rng = np.random.default_rng(2)
    pts = rng.random((400, 2))
    ei, _ = knn_edges(torch.from_numpy(pts.astype(np.float32)), variant="radius", radius=0.05,
                      max_neighbors=64)
    d2 = ((pts[:, None] - pts[None]) ** 2).sum(-1)
    np.fill_diagonal(d2, np.inf)
    expected = {(j, i) for i, j in zip(*np.nonzero(d2 < 0.05 ** 2))}
    assert set(map(tuple, ei.t().tolist())) == expected


def test_bad_variant_and_shape_are_errors():
    with pytest.raises(GraphEdgeError, match="unknown graph.variant 'star'"):
        knn_edges(torch.rand(10, 2), variant="star")
    with pytest.raises(GraphEdgeError, match=r"\[M, 2\]"):
        knn_edges(torch.rand(10, 3))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_gpu_edges_equal_cpu_edges():
    p = torch.rand(5000, 2)
    cpu, _ = knn_edges(p, 6)
    gpu, _ = knn_edges(p.cuda(), 6)
    assert (cpu.sort(0).values == gpu.cpu().sort(0).values).float().mean() > 0.999
