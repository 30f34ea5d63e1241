"""The initial essential matrix ``E0`` from minimal subsets: it decides the epipolar graph's nodes.

Two ways (``graph.e0_method``): the eight-point algorithm on the highest-confidence matches, or a
short RANSAC over eight-point minimal samples scored by the Sampson distance. Points are
normalized homogeneous ``[N, 3]`` (``K^-1 [u, v, 1]^T``); ``x2^T E0 x1 = 0``.
"""
from __future__ import annotations

import numpy as np

from epigraph_vo.errors import EpigraphError
from epigraph_vo.geometry.epipolar import eight_point, hartley_normalization, sampson_distance

E0_METHODS = ("eight_point", "ransac")
SAMPLE = 8  # the eight-point minimal sample (linear, no polynomial solver needed)
LO_STEPS = 4  # at most this many refits of the best hypothesis on its inliers
SCORED = 1000  # matches a hypothesis is ranked on: enough to tell a good E from a bad one


class InitialEssentialError(EpigraphError):
    """An unknown E0 method or too few matches for one."""


def e0_eight_point(x1: np.ndarray, x2: np.ndarray, conf: np.ndarray | None, top: int) -> np.ndarray:
    """Eight-point on the ``top`` most confident matches (all of them without ``conf``)."""
    if conf is not None and 0 < top < len(x1):
        best = np.argsort(-np.asarray(conf), kind="stable")[:max(top, SAMPLE)]
        x1, x2 = x1[best], x2[best]
    return eight_point(x1, x2)


def _samples(n: int, iterations: int, rng: np.random.Generator) -> np.ndarray:
    """``[I, 8]`` indices; without repeats for small sets, where repeats would be common."""
    if n <= 512:
        return np.argsort(rng.random((iterations, n)), axis=1)[:, :SAMPLE]
    return rng.integers(0, n, size=(iterations, SAMPLE))  # a repeat (p < 6%) only wastes a draw


def _minimal_solutions(x1: np.ndarray, x2: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """``[I, 3, 3]`` essential matrices, one per sample, from one shared Hartley normalization."""
    T1, T2 = hartley_normalization(x1), hartley_normalization(x2)
    y1, y2 = x1[samples] @ T1.T, x2[samples] @ T2.T  # [I, 8, 3]
    A = (y2[..., :, None] * y1[..., None, :]).reshape(*samples.shape, 9)  # row-major E
    F = np.linalg.svd(A)[2][:, -1].reshape(-1, 3, 3)
    U, _, Vt = np.linalg.svd(T2.T @ F @ T1)
    return U @ np.diag([1.0, 1.0, 0.0]) @ Vt


def batched_sampson(E: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Sampson distances of ``[N]`` matches under each of ``[I, 3, 3]`` matrices: ``[I, N]``
    float32.

    Every term is linear in ``E``, so each is one ``[N, 9|3] x [., I]`` product, in float32:
    enough to compare with tau. Done in torch, so that the graph's k-NN that follows shares its
    thread pool (numpy's BLAS threads would keep spinning against it on a small CPU).
    """
    import torch
    E = torch.from_numpy(np.ascontiguousarray(E, dtype=np.float32))
    x1 = torch.from_numpy(np.ascontiguousarray(x1, dtype=np.float32))
    x2 = torch.from_numpy(np.ascontiguousarray(x2, dtype=np.float32))
    A = (x2[:, :, None] * x1[:, None, :]).reshape(-1, 9)
    num = (A @ E.reshape(-1, 9).T).square_()
    den = ((x1 @ E[:, 0, :].T).square_() + (x1 @ E[:, 1, :].T).square_()
           + (x2 @ E[:, :, 0].T).square_() + (x2 @ E[:, :, 1].T).square_())
    return (num / den.clamp_min_(1e-30)).T.numpy()


def _subset(n: int, size: int, rng: np.random.Generator):
    """A random ``size``-subset of ``range(n)`` (everything when ``n <= size``)."""
    return rng.choice(n, size, replace=False) if n > size else slice(None)


def _refit(E: np.ndarray, x1: np.ndarray, x2: np.ndarray, tau: float, rng: np.random.Generator):
    """Local optimization: eight-point on (up to ``SCORED``) inliers while support grows.

    Returns ``(E, sampson [N])``; a minimal sample is noisy, the set of its inliers is not.
    """
    d = sampson_distance(E, x1, x2)
    for _ in range(LO_STEPS):
        inliers = np.flatnonzero(d < tau)
        if len(inliers) < SAMPLE:
            break
        use = inliers[_subset(len(inliers), SCORED, rng)]
        E_new = eight_point(x1[use], x2[use])
        d_new = sampson_distance(E_new, x1, x2)
        gain = np.count_nonzero(d_new < tau) - len(inliers)
        if gain < 0:
            break
        E, d = E_new, d_new
        if gain == 0:
            break
    return E, d


def e0_ransac(x1: np.ndarray, x2: np.ndarray, tau: float, iterations: int,
              rng: np.random.Generator, pool: np.ndarray | None = None):
    """``(E0, sampson [N])``: the hypothesis with most matches of Sampson distance < ``tau``,
    refit on its inliers (:func:`_refit`).

    pool: indices the minimal samples are drawn from (default: all matches). Hypotheses are
    ranked on a random ``SCORED`` subset (preemptive scoring); the refits see every match.
    """
    pool = np.arange(len(x1)) if pool is None else pool
    hypotheses = _minimal_solutions(x1, x2, pool[_samples(len(pool), max(1, iterations), rng)])
    scored = _subset(len(x1), SCORED, rng)
    best = int(np.argmax((batched_sampson(hypotheses, x1[scored], x2[scored]) < tau).sum(1)))
    return _refit(hypotheses[best], x1, x2, tau, rng)


def _pool(conf: np.ndarray | None, size: int) -> np.ndarray | None:
    """The ``size`` most confident matches, where minimal samples are most likely all inliers."""
    if conf is None or size <= 0 or size >= len(conf):
        return None
    return np.argpartition(-np.asarray(conf), max(size, SAMPLE) - 1)[:max(size, SAMPLE)]


def initial_essential(x1: np.ndarray, x2: np.ndarray, conf: np.ndarray | None = None,
                      method: str = "ransac", top: int = 64, iterations: int = 64,
                      tau: float = 1e-4, seed: int = 0,
                      pool: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(E0 [3, 3], sampson [N])``: the initial essential matrix and every match's distance to it.

    ``pool`` (ransac): draw minimal samples from the ``pool`` most confident matches (0 = all).
    """
    if method not in E0_METHODS:
        raise InitialEssentialError(f"unknown graph.e0_method '{method}' "
                                    f"(known: {', '.join(E0_METHODS)})")
    if len(x1) < SAMPLE:
        raise InitialEssentialError(f"E0 needs at least {SAMPLE} matches, got {len(x1)}")
    if method == "eight_point":
        E0 = e0_eight_point(x1, x2, conf, top)
        return E0, sampson_distance(E0, x1, x2)
    return e0_ransac(x1, x2, tau, iterations, np.random.default_rng(seed), _pool(conf, pool))
