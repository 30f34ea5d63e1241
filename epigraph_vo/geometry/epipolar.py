"""Two-view epipolar geometry on normalized points: Sampson distance, weighted eight-point,
projection onto the essential manifold, and decomposition of ``E`` with cheirality.

All points are normalized homogeneous ``[N, 3]`` (``K^-1 [u, v, 1]^T``); ``E`` satisfies
``x2^T E x1 = 0`` with ``E = [t]x R`` and ``X_2 = R X_1 + t``.
"""
from __future__ import annotations

import numpy as np

from epigraph_vo.errors import EpigraphError

_W = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


class EpipolarError(EpigraphError):
    """Too few or degenerate correspondences for an epipolar estimate."""


def _homogeneous(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] not in (2, 3):
        raise EpipolarError(f"points must be [N, 2] or [N, 3], got {x.shape}")
    return np.column_stack([x, np.ones(len(x))]) if x.shape[1] == 2 else x / x[:, 2:3]


def sampson_distance(E: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """The Sampson distance of each correspondence (the paper's equation), ``[N]``.

    ``d = (x2^T E x1)^2 / ((E x1)_1^2 + (E x1)_2^2 + (E^T x2)_1^2 + (E^T x2)_2^2)``, in squared
    normalized-image units (the paper's tau = 1e-4 refers to this quantity): the square of
    :func:`sampson_residuals`.
    """
    return sampson_residuals(E, _homogeneous(x1), _homogeneous(x2)) ** 2


def sampson_residuals(E: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Signed Sampson errors ``[N]`` of ``E`` on ``N`` normalized homogeneous correspondences
    (``[N, 3]``; their squares are :func:`sampson_distance`)."""
    return sampson_terms(E, uv_columns(x1), uv_columns(x2))[0]


def uv_columns(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(u, v)`` columns of homogeneous ``[N, 3]`` points, divided by their last coordinate
    (vector ops over ``N`` are several times faster than ``[N, 3] @ [3, 3]`` products in numpy)."""
    x = np.asarray(x, float)
    return np.ascontiguousarray(x[:, 0] / x[:, 2]), np.ascontiguousarray(x[:, 1] / x[:, 2])


def _apply(M, u, v, rows: int = 3):
    """The first ``rows`` rows of ``M [u, v, 1]^T``, each ``[N]``."""
    return [M[i, 0] * u + M[i, 1] * v + M[i, 2] for i in range(rows)]


def sampson_terms(E: np.ndarray, p1, p2):
    """The Sampson error's parts on :func:`uv_columns` ``p1``, ``p2``: ``(e, num, den, Ex1,
    Etx2)`` with ``e = num / sqrt(den)`` signed, ``num = x2^T E x1``, ``den`` its gradient's
    squared norm, and the rows of ``E x1`` (three) and ``E^T x2`` (the two ``den`` needs)."""
    Ex1 = _apply(E, *p1)
    Etx2 = _apply(E.T, *p2, rows=2)
    num = p2[0] * Ex1[0] + p2[1] * Ex1[1] + Ex1[2]
    den = np.maximum(Ex1[0] ** 2 + Ex1[1] ** 2 + Etx2[0] ** 2 + Etx2[1] ** 2, 1e-300)
    return num / np.sqrt(den), num, den, Ex1, Etx2


def hartley_normalization(x: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """The 3x3 similarity that moves the (weighted) centroid to 0 and the mean distance to sqrt(2)."""
    x = _homogeneous(x)[:, :2]
    w = np.ones(len(x)) if weights is None else np.asarray(weights, dtype=float)
    wsum = max(w.sum(), 1e-300)
    c = (w[:, None] * x).sum(0) / wsum
    d = (w * np.linalg.norm(x - c, axis=1)).sum() / wsum
    s = np.sqrt(2.0) / max(d, 1e-12)
    return np.array([[s, 0.0, -s * c[0]], [0.0, s, -s * c[1]], [0.0, 0.0, 1.0]])


def project_to_essential(E: np.ndarray) -> np.ndarray:
    """The closest essential matrix in Frobenius norm: singular values ``(1, 1, 0)``, unit scale."""
    U, _, Vt = np.linalg.svd(np.asarray(E, dtype=float))
    return U @ np.diag([1.0, 1.0, 0.0]) @ Vt


def eight_point(x1: np.ndarray, x2: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """The normalized eight-point algorithm with per-match weights.

    Minimizes ``sum_i w_i (x2_i^T E x1_i)^2``: the eigenvector of the smallest eigenvalue of the
    weighted ``A^T W A`` (Hartley-normalized), mapped back and projected onto the essential
    manifold. Matches with zero weight have no influence. Returns ``E`` with ``|E|_F = sqrt(2)``.
    """
    x1, x2 = _homogeneous(x1), _homogeneous(x2)
    w = np.ones(len(x1)) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
    if len(x1) != len(x2) or len(w) != len(x1):
        raise EpipolarError(f"mismatched inputs: {len(x1)} vs {len(x2)} points, {len(w)} weights")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise EpipolarError("weights must be finite and non-negative")
    if np.count_nonzero(w > 0) < 8:
        raise EpipolarError(f"eight-point needs 8 weighted matches, got {np.count_nonzero(w > 0)}")
    T1, T2 = hartley_normalization(x1, w), hartley_normalization(x2, w)
    y1, y2 = x1 @ T1.T, x2 @ T2.T
    A = (y2[:, :, None] * y1[:, None, :]).reshape(-1, 9)  # row i: vec(y2 y1^T), row-major E
    M = (A * w[:, None]).T @ A
    _, vecs = np.linalg.eigh(M)
    En = vecs[:, 0].reshape(3, 3)
    return project_to_essential(T2.T @ En @ T1)


def decompose_essential(E: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The four ``(R, t)`` of an essential matrix, ``|t| = 1``: (R1, t), (R1, -t), (R2, t), (R2, -t)."""
    U, _, Vt = np.linalg.svd(np.asarray(E, dtype=float))
    if np.linalg.det(U) < 0:
        U = -U
    if np.linalg.det(Vt) < 0:
        Vt = -Vt
    R1, R2 = U @ _W @ Vt, U @ _W.T @ Vt
    t = U[:, 2]
    return [(R1, t), (R1, -t), (R2, t), (R2, -t)]


def triangulate_depths(R: np.ndarray, t: np.ndarray, x1: np.ndarray, x2: np.ndarray):
    """Depths of each point in both cameras (midpoint of the two rays), ``([N], [N])``."""
    x1, x2 = _homogeneous(x1), _homogeneous(x2)
    # Solve z1 * R x1 + t = z2 * x2 in least squares: [R x1, -x2] [z1, z2]^T = -t
    a = x1 @ R.T
    b = -x2
    aa, ab, bb = (a * a).sum(1), (a * b).sum(1), (b * b).sum(1)
    at, bt = a @ t, b @ t
    det = aa * bb - ab * ab
    det = np.where(np.abs(det) < 1e-12, 1e-12, det)
    z1 = (-at * bb + bt * ab) / det
    z2 = (-bt * aa + at * ab) / det
    return z1, z2


def recover_relative_pose(E: np.ndarray, x1: np.ndarray, x2: np.ndarray,
                          mask: np.ndarray | None = None):
    """Choose among the four decompositions by cheirality (most points in front of both cameras).

    Returns ``(R, t, n_front)`` with ``X_2 = R X_1 + t`` and ``|t| = 1``, as OpenCV's
    ``recoverPose``; the pose of camera 2 in camera 1 is ``inv([R | t])``.
    """
    x1, x2 = _homogeneous(x1), _homogeneous(x2)
    if mask is not None:
        x1, x2 = x1[mask], x2[mask]
    best = None
    for R, t in decompose_essential(E):
        z1, z2 = triangulate_depths(R, t, x1, x2)
        n_front = int(np.count_nonzero((z1 > 0) & (z2 > 0)))
        if best is None or n_front > best[2]:
            best = (R, t, n_front)
    return best
