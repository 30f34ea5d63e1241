"""`epigraph-vo pose`: the relative pose of two images, or of a matches file.

Prints ``T_rel`` (the pose of camera 2 in camera 1, ``CONVENTIONS.md``), its rotation ``q``
``(w, x, y, z)`` and translation ``t`` (unit length unless the solver predicts a scale), the match
and node counts and the milliseconds of each stage. With ``--json`` the last line of stdout is one
JSON object with the keys ``T``, ``q``, ``t``, ``matches``, ``nodes``, ``inliers``, ``method`` and
``timing_ms``.
"""
from __future__ import annotations

import json
import logging
import time

from epigraph_vo.errors import EpigraphError
from epigraph_vo.timing import ms_since

NAME = "pose"
HELP = "relative pose of camera 2 in camera 1 from two images or from a matches .npz"
MIN_MATCHES = 8
# Median parallax (px) beyond the best pure rotation below which a pair shows no translation:
# about SIFT's localisation noise, so the direction of travel would be noise.
MIN_PARALLAX_PX = 0.5

log = logging.getLogger(__name__)


class PoseError(EpigraphError):
    """Bad input for `pose`: unreadable images, bad intrinsics, too few matches, no pose."""


def add_arguments(parser) -> None:
    parser.add_argument("images", nargs="*", metavar="IMG", help="image 1 and image 2")
    parser.add_argument("--matches", metavar="FILE.npz",
                        help="matches instead of images: kpts0, kpts1 [N, 2] px, optional conf [N]")
    parser.add_argument("--intrinsics", nargs=4, type=float, required=True,
                        metavar=("FX", "FY", "CX", "CY"), help="camera of image 1, px")
    parser.add_argument("--intrinsics2", nargs=4, type=float, metavar=("FX", "FY", "CX", "CY"),
                        help="camera of image 2, px (default: the same as image 1)")
    parser.add_argument("--config", help="YAML config (plain or ROS parameter file)")
    parser.add_argument("--matcher", help="matcher: sift | loftr | xfeat (default: matcher.name)")
    parser.add_argument("--method",
                        help="solver: ransac | magsac | network (default: solver.method)")
    parser.add_argument("--model", help="network model ARCHITECTURE/HEAD (default: solver.model)")
    parser.add_argument("--json", action="store_true", help="end stdout with one JSON line")


def _config(args):
    from epigraph_vo.config import load
    overrides = {"matcher.name": args.matcher, "solver.method": args.method,
                 "solver.model": args.model}
    return load(args.config, {k: v for k, v in overrides.items() if v is not None})


def _K(values, flag: str):
    import numpy as np
    fx, fy, cx, cy = values
    if not (np.isfinite(values).all() and fx > 0 and fy > 0):
        raise PoseError(f"{flag}: FX and FY must be positive and all four finite, got {values}")
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def _read_image(path: str):
    import cv2
    img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise PoseError(f"{path}: cannot read image")
    return img


def _matches(args, cfg, timing: dict):
    """Matches from ``--matches`` or by matching the two images (timed ``load``, ``match``)."""
    from epigraph_vo.matching import make_matcher
    from epigraph_vo.matching.matches_file import load_matches
    tic = time.perf_counter()
    if args.matches:
        if args.images:
            raise PoseError("give either two images or --matches FILE.npz, not both")
        matches = load_matches(args.matches)
        timing["load"] = ms_since(tic)
        return matches
    if len(args.images) != 2:
        raise PoseError(f"expected two images (or --matches FILE.npz), got {len(args.images)}")
    images = [_read_image(p) for p in args.images]
    (h0, w0), (h1, w1) = images[0].shape, images[1].shape
    if (h0, w0) != (h1, w1) and args.intrinsics2 is None:
        # one K cannot describe two image sizes; a pose from the wrong K is silently wrong
        raise PoseError(f"the images are {w0}x{h0} and {w1}x{h1} px but only --intrinsics is given: "
                        "give --intrinsics2 for image 2")
    timing["load"] = ms_since(tic)
    matcher = make_matcher(cfg.matcher)
    tic = time.perf_counter()
    matches = matcher.match(*images)
    timing["match"] = ms_since(tic)
    return matches


def rotation_parallax_px(matches, K0, K1, rounds: int = 3) -> tuple[float, float]:
    """``(px, deg)``: the median distance (px, image 2) between the matches and the best
    rotation-only prediction ``K1 R K0^-1 x``, and that rotation's angle. It is the parallax no
    rotation explains, so about 0 for identical images and for a camera turning in place. The
    rotation is an orthogonal Procrustes fit on the rays, refitted ``rounds`` times on the
    better half of the matches (outliers)."""
    import numpy as np

    from epigraph_vo.geometry import rotation_angle_deg
    x0 = np.column_stack([matches.kpts0, np.ones(len(matches))])
    rays0 = x0 @ np.linalg.inv(K0).T
    rays1 = np.column_stack([matches.kpts1, np.ones(len(matches))]) @ np.linalg.inv(K1).T
    rays0 /= np.linalg.norm(rays0, axis=1, keepdims=True)
    rays1 /= np.linalg.norm(rays1, axis=1, keepdims=True)
    keep = np.ones(len(matches), dtype=bool)
    for _ in range(rounds):
        U, _, Vt = np.linalg.svd(rays0[keep].T @ rays1[keep])  # rays1 ~ R rays0
        R = Vt.T @ np.diag([1.0, 1.0, np.linalg.det(Vt.T @ U.T)]) @ U.T
        predicted = rays0 @ (K1 @ R).T
        residual = np.linalg.norm(matches.kpts1 - predicted[:, :2] / predicted[:, 2:3], axis=1)
        keep = residual <= np.median(residual)
    return float(np.median(residual)), float(rotation_angle_deg(R))


def _check_parallax(matches, K0, K1) -> None:
    """PoseError when no translation shows in the matches: its direction would be noise."""
    px, deg = rotation_parallax_px(matches, K0, K1)
    if px < MIN_PARALLAX_PX:
        raise PoseError(f"no parallax: a {deg:.2f} deg rotation alone explains the {len(matches)} matches "
                        f"to a median {px:.2f} px (under {MIN_PARALLAX_PX} px: identical or still images, "
                        "or a camera turning in place); the translation cannot be observed")


def pose_report(estimate, n_matches: int, method: str, timing: dict) -> dict:
    """The JSON-ready result: T (4x4 nested list), q (w, x, y, z), t, counts, timing_ms."""
    from epigraph_vo.geometry import rot_to_quat
    T = estimate.T_rel
    return {"T": T.tolist(), "q": rot_to_quat(T[:3, :3]).tolist(), "t": T[:3, 3].tolist(),
            "matches": int(n_matches), "nodes": int(estimate.n_nodes),
            "inliers": int(estimate.inliers.sum()), "method": method,
            "timing_ms": {k: round(float(v), 3) for k, v in timing.items()}}


def _print_human(report: dict) -> None:
    print("T_rel (pose of camera 2 in camera 1):")
    for row in report["T"]:
        print("  " + "  ".join(f"{v: .6f}" for v in row))
    print("q (w, x, y, z): " + " ".join(f"{v:.6f}" for v in report["q"]))
    print("t:              " + " ".join(f"{v:.6f}" for v in report["t"]))
    print(f"method {report['method']}: {report['matches']} matches, {report['inliers']} inliers, "
          f"{report['nodes']} graph nodes")
    print("timing ms: " + ", ".join(f"{k} {v:.1f}" for k, v in report["timing_ms"].items()))


def run(args) -> int:
    from epigraph_vo.solvers import make_solver
    cfg = _config(args)
    K0 = _K(args.intrinsics, "--intrinsics")
    K1 = K0 if args.intrinsics2 is None else _K(args.intrinsics2, "--intrinsics2")
    timing: dict = {}
    matches = _matches(args, cfg, timing)
    if len(matches) < MIN_MATCHES:
        raise PoseError(f"{len(matches)} matches, a relative pose needs at least {MIN_MATCHES}")
    _check_parallax(matches, K0, K1)
    solver = make_solver(cfg)
    estimate = solver.solve(matches, K0, K1)
    if not estimate.ok:
        raise PoseError(f"no pose from {len(matches)} matches: {estimate.message}")
    timing.update(estimate.timing_ms)
    timing["total"] = sum(timing.values())
    report = pose_report(estimate, len(matches), cfg.solver.method, timing)
    _print_human(report)
    if args.json:
        print(json.dumps(report))
    return 0
