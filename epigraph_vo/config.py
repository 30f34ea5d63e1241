"""The one typed configuration of epigraph_vo.

Every tunable parameter is defined here, once, by :func:`param`: its default, the one-line comment
that ``config/vo.yaml``, ``config/train.yaml`` and the ROS parameter descriptions show, and what it
allows (a range, a set of choices, a length). The node declares one ROS parameter per leaf, named
by its dotted path (``matcher.name``, ``graph.k``), so ROS parameter names mirror the nested keys.

A config is checked completely when it is built (:func:`from_dict`, :func:`load`,
:func:`load_train`, :func:`load_suite`; the CLI, ``replay``, ``train`` and the node all build
theirs that way): unknown keys, wrong types, values out of range, non-finite numbers, lists of the
wrong length and inconsistent pairs of keys each raise one :class:`ConfigError` that names the
dotted key and what it allows. Code that receives a config never re-checks it.

A file may be plain nested YAML, or a ROS 2 parameter file (``node_name: ros__parameters: ...``,
including the ``/**`` wildcard); both give the same config.
"""
from __future__ import annotations

import dataclasses
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml

from epigraph_vo.errors import EpigraphError
from epigraph_vo.files import atomic_write_text


class ConfigError(EpigraphError):
    """A config file or override that does not fit the schema."""


# -- the schema's vocabulary ------------------------------------------------------------------


def param(default, doc: str, *, choices=(), ge=None, gt=None, le=None, lt=None, length=None,
          items: dict | None = None, of: type | None = None,
          check: Callable[[Any], str | None] | None = None):
    """A config key: its ``default``, its one-line ``doc`` and what it allows.

    choices: the allowed values; ge/gt/le/lt: bounds (numbers are also required to be finite);
    length: a list's length (an int, or ``(min, max)`` with ``max`` None for unbounded); items:
    the same rules for every item of a list (``dict(gt=0)``); of: a list's item type (default: the
    type of the default's first item); check: ``value -> message or None`` for what the others
    cannot say (the message completes "expected ...").
    """
    if isinstance(default, list) and of is None and default:
        of = type(default[0])
    meta = {"doc": doc, "rules": dict(choices=tuple(choices), ge=ge, gt=gt, le=le, lt=lt,
                                      length=length, items=items, of=of, check=check)}
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)


def section(factory, doc: str):
    """A nested section of the config (a dataclass), with the comment its YAML header shows."""
    return field(default_factory=factory, metadata={"doc": doc})


DEVICE_RE = re.compile(r"^(auto|cpu|cuda(:\d+)?)$")


def _device(value: str) -> str | None:
    return None if DEVICE_RE.match(value) else "auto, cpu, cuda or cuda:N"


def _ordered(value: list) -> str | None:
    return None if all(a <= b for a, b in zip(value, value[1:])) else "a range [low, high] with low <= high"


def _name(value: str) -> str | None:
    """A ROS name (topic or frame): non-empty, no whitespace."""
    return None if value and not any(c.isspace() for c in value) else "a non-empty name without spaces"


def _extrinsic(value: list) -> str | None:
    norm = math.sqrt(sum(float(v) ** 2 for v in value[3:]))
    return None if norm > 1e-9 else "x y z qw qx qy qz with a non-zero quaternion"


def _intrinsics(value: list) -> str | None:
    return None if not value or (value[0] > 0 and value[1] > 0) else "fx fy cx cy with fx, fy > 0 (or empty)"


# -- pipeline sections (the node and replay) -------------------------------------------------


@dataclass
class MatcherConfig:
    """Keypoint matching between two images (epigraph_vo.matching)."""

    name: str = param("sift", "sift (offline default) | loftr (the paper's) | xfeat | orb",
                      choices=("sift", "loftr", "xfeat", "orb"))
    max_matches: int = param(6000, "cap on matches per pair (the paper keeps up to 6000)", ge=5)
    max_side: int = param(640, "describe frames downscaled so the longer side is at most this, px "
                          "(0 = full size); matches stay in original pixels (BENCHMARKS.md, issue 15)",
                          check=lambda v: None if v == 0 or v >= 32 else "0 or at least 32")
    device: str = param("auto", "the matcher's: auto | cpu | cuda | cuda:N", check=_device)
    sift_features: int = param(4000, "SIFT keypoints detected per frame", ge=8)
    sift_ratio: float = param(0.8, "Lowe's ratio test threshold", gt=0.0, le=1.0)
    sift_mutual: bool = param(False, "also require the reverse match to agree")
    sift_search: str = param("bf", "bf (exact) | flann (approximate kd-trees: pays off at thousands "
                             "of keypoints)", choices=("bf", "flann"))
    loftr_pretrained: str = param("outdoor", "outdoor | indoor (kornia's pretrained sets)",
                                  choices=("outdoor", "indoor"))
    loftr_weights: str = param("", "local checkpoint path; empty = kornia's download where online")
    loftr_fp16: bool = param(True, "half precision on CUDA")
    loftr_threshold: float = param(0.2, "LoFTR coarse match score threshold (kornia's default)",
                                   gt=0.0, lt=1.0)
    cache_frames: int = param(4, "frames whose features are kept for reuse across pairs (LRU)", ge=2)
    xfeat_top_k: int = param(4096, "XFeat* keypoints per frame", ge=8)
    orb_features: int = param(2000, "ORB keypoints kept per frame, spread over a grid (ORB-SLAM's "
                              "count for KITTI)", ge=8)
    orb_ratio: float = param(0.8, "ORB: ratio test on Hamming distances", gt=0.0, le=1.0)


@dataclass
class GraphConfig:
    """The epipolar graph built from a pair's matches (epigraph_vo.graph)."""

    k: int = param(6, "neighbours per node in image 1 (the paper's k)", ge=1)
    variant: str = param("knn", "knn | soft | mutual | radius (the paper's ablation)",
                         choices=("knn", "soft", "mutual", "radius"))
    radius: float = param(0.05, "radius variant: neighbourhood in normalized image-1 coordinates", gt=0.0)
    soft_sigma: float = param(0.02, "soft variant: Gaussian width of edge weights (normalized coords)",
                              gt=0.0)
    tau: float = param(1.0, "Sampson threshold (normalized units^2) that keeps a node; 1 keeps every "
                       "match, as the shipped models do (the paper's 1e-4 prunes: docs/NETWORK.md)",
                       gt=0.0)
    e0_method: str = param("poselib", "eight_point (top-confidence matches) | ransac (short RANSAC) "
                           "| poselib (LO-RANSAC, and E1 on the rest)",
                           choices=("eight_point", "ransac", "poselib"))
    e0_top: int = param(64, "eight_point: number of highest-confidence matches used", ge=8)
    e0_iterations: int = param(1000, "ransac: hypotheses drawn for E0; poselib: the cap of E0's and "
                               "E1's LO-RANSAC (the shipped models trained at 5000; 1000 halves the "
                               "graph's time for the same poses: docs/BENCHMARKS.md)", ge=1)
    min_nodes: int = param(16, "fewer nodes after pruning triggers the documented fallback", ge=8)
    extra_features: bool = param(False, "coordinates: append confidence and flow to the 6-D node "
                                 "features")
    radius_max_neighbors: int = param(32, "radius variant: cap on neighbours per node (bounds memory)",
                                      ge=1)
    e0_seed: int = param(0, "ransac: seed of the minimal-sample draws (reproducible graphs)", ge=0)
    e0_pool: int = param(256, "ransac: draw minimal samples from this many most confident matches "
                         "(0 = all)", check=lambda v: None if v == 0 or v >= 8 else "0 or at least 8")
    e0_threshold_px: float = param(1.0, "poselib: E0's and E1's inlier threshold (Sampson error, px)",
                                   gt=0.0)
    node_features: str = param("residuals", "coordinates ([x1_hat; x2_hat], the paper's) | "
                               "residuals (motion-free fit to E0 and E1; needs e0_method: poselib)",
                               choices=("coordinates", "residuals"))

    def problems(self) -> dict[str, str]:
        if self.node_features == "residuals" and self.e0_method != "poselib":
            return {"node_features": "coordinates, or residuals with graph.e0_method: poselib"}
        if self.node_features == "residuals" and self.extra_features:
            return {"extra_features": "false with graph.node_features: residuals (it extends "
                                      "the coordinates)"}
        return {}


@dataclass
class SolverConfig:
    """The relative-pose solver (epigraph_vo.solvers, epigraph_vo.network)."""

    method: str = param("network", "ransac | magsac | poselib | network (default: the shipped "
                        "network, MODEL_CARD.md) | regressor (a CNN baseline)",
                        choices=("ransac", "magsac", "poselib", "network", "regressor"))
    threshold_px: float = param(1.0, "classical solvers and the network's consensus: inlier threshold "
                                "in pixels", gt=0.0)
    confidence: float = param(0.999, "classical solvers and the network's consensus: RANSAC "
                              "confidence", gt=0.0, lt=1.0)
    poselib_max_iterations: int = param(10000, "poselib (also the network's consensus): RANSAC "
                                        "iteration cap (~15 us each)", ge=1)
    poselib_min_iterations: int = param(100, "poselib (also the network's consensus): iterations "
                                        "drawn before its adaptive stop may end the search "
                                        "(PoseLib's own default 1000 costs 4x the time for the same "
                                        "poses: docs/BENCHMARKS.md)", ge=1)
    model: str = param("", "network: shipped model name, empty = the benchmark winner; regressor: "
                       "posenet | rpnet | rpnet_plus | diffposenet/coarse | diffposenet/fine")
    device: str = param("auto", "network and regressor: auto | cpu | cuda | cuda:N", check=_device)
    torch_threads: int = param(1, "network and regressor: torch CPU threads, process-wide (more "
                               "oversubscribe a small CPU); 0 = torch's", ge=0)
    refine_kernel_px: float = param(0.5, "network: Geman-McClure kernel (px) of the consensus score "
                                    "and refinement, and of the nullspace head's own refinement "
                                    "without consensus (0 = off there)", ge=0.0)
    consensus: str = param("poselib", "network: robust stage over all matches, guided by the "
                           "weights, the classical pose a candidate: poselib | magsac | both | "
                           "none (the head alone); MODEL@CONSENSUS overrides it",
                           choices=("poselib", "magsac", "both", "none"))
    consensus_prior: float = param(0.1, "network consensus: weight each match keeps in the score "
                                   "beside the network's (1 = every match alike: the network only "
                                   "proposes)", ge=0.0, le=1.0)
    consensus_min_support: float = param(1.0, "network consensus: a pose is chosen only if it "
                                         "explains this share of the matches the best classical "
                                         "pose explains (1: never fewer; 0: the weights alone decide)",
                                         ge=0.0, le=1.0)
    arc_min_support: float = param(0.3, "network consensus: where the chosen pose moves the camera "
                                   "off a car's arc (odometry.max_arc_deviation_deg; 90 turns "
                                   "this off), the cheapest candidate on the arc, the arc's own "
                                   "one-yaw consensus among them, replaces it if it explains at "
                                   "least this share of its inliers (repeated structure, or a "
                                   "vehicle alongside, outvotes the true motion with a sideways "
                                   "one). The odometry tracks with the pose it replaced and tries "
                                   "the arc's first among its runners-up", gt=0.0, le=1.0)

    def problems(self) -> dict[str, str]:
        consensus = self.model.rpartition("@")[2] if "@" in self.model else self.consensus
        if consensus != "none" and self.refine_kernel_px == 0:
            return {"refine_kernel_px": "> 0 while solver.consensus scores with it (0 only with "
                                        "consensus: none)"}
        return {}


@dataclass
class OdometryConfig:
    """Chaining relative poses into a trajectory (epigraph_vo.odometry)."""

    keyframe_buffer: int = param(10, "keyframes kept (the BA window reads from them)", ge=1)
    kf_min_parallax_px: float = param(12.0, "new keyframe once the median inlier flow exceeds this "
                                      "(6, a keyframe every frame at driving speed, gave the "
                                      "tuning drive a steadier scale but, with BA on, node steps "
                                      "of up to 3x the true motion: docs/BENCHMARKS.md)", ge=0.0)
    kf_min_inlier_ratio: float = param(0.5, "... or once inliers fall below this share of the "
                                       "keyframe's", ge=0.0, le=1.0)
    kf_max_gap: int = param(5, "... or after this many frames since the keyframe", ge=1)
    min_matches: int = param(30, "fewer matches than this means tracking is lost for the frame", ge=5)
    min_inliers: int = param(20, "fewer solver inliers than this means tracking is lost", ge=5)
    max_rotation_dps: float = param(45.0, "a pair that rotates faster than this (deg/s over the "
                                    "time between its frames, and over the time since the last "
                                    "frame for the turn its pose implies from there) is not "
                                    "believed: it is retried on "
                                    "the previous frame, else lost (a car's sharpest turns are "
                                    "30-35 deg/s; raise it for a hand-held or flying camera)", gt=0.0)
    max_lateral_accel_mps2: float = param(10.0, "a pair that turns faster (rad/s; since its "
                                          "keyframe, and since the last frame) than this "
                                          "over the scale policy's speed (m/s) is not believed: a "
                                          "car's tyres hold 8-10 m/s^2, 19 deg/s at 30 m/s. "
                                          "Retried on the previous frame, else lost; raise it for "
                                          "a hand-held or flying camera", gt=0.0)
    max_arc_deviation_deg: float = param(20.0, "a pair whose camera moved farther than this plus "
                                         "half its rotation off the optical axis is not believed: "
                                         "a car drives along the arc of its turn (Scaramuzza et "
                                         "al., ICCV 2009), and a wrong pose of a few far inliers "
                                         "slides sideways (the tuning drives' correct steps stay "
                                         "within 4 deg: 20 leaves a camera mounted 15 deg off the "
                                         "car's axis a margin). Retried on the previous frame, else "
                                         "lost; the network's consensus looks for a pose on the arc "
                                         "instead (solver.arc_min_support); 90 disables both (a "
                                         "hand-held or flying camera)",
                                         gt=0.0, le=90.0)
    max_reverse_mps: float = param(3.0, "a pair whose camera moved backwards while the measured "
                                   "speed (the scale policy's filter, or the external speed) is "
                                   "above this is not believed: a car stops before it reverses, "
                                   "and a wrong pose of far inliers at speed can flip its "
                                   "translation. Retried as the other gates; raise it for a "
                                   "hand-held or flying camera, or one that looks backwards", gt=0.0)
    runners_up: bool = param(True, "where the keyframe, the previous frame and the guided "
                             "matches all fail and a pose was refused as motion (a turn, a step "
                             "off the arc, reversing), try the runners-up of the solver's pose on "
                             "the plain matches, best first, before the predicted motion; not the "
                             "guided matches', which serve the prediction. They are the network's "
                             "other consensus candidates: leaving a turn its winner's translation "
                             "can flip, a pose of far inliers, while its second hypothesis has the "
                             "motion; where the car's arc replaced the consensus' pose "
                             "(solver.arc_min_support), the pose on the arc is the first. The "
                             "classical solvers have none")
    guided_retry: bool = param(True, "where a frame is lost on the keyframe and on the previous "
                               "frame, match it once more against the nearer of the two among "
                               "the candidates near the epipolar lines of the motion constant "
                               "velocity predicts (at highway speed 1 s apart, 2-3x the inliers "
                               "of the plain ratio test); sift and orb (loftr and xfeat skip it)")
    guided_band_px: float = param(8.0, "guided_retry: the band either side of a predicted "
                                  "epipolar line, in pixels of the matcher's working image",
                                  gt=0.0)
    guided_from_prediction: bool = param(True, "guided_retry: where the solver's pose on the guided "
                                         "matches is not believed, refine the predicted motion on "
                                         "them instead (ORB-SLAM's motion-model tracking: it keeps "
                                         "the translation's sign), and hold that to the same gates; "
                                         "loftr and xfeat, which have no guided search: on their "
                                         "plain matches")
    scale_policy: str = param("ground_plane", "ground_plane | regressed (network) | constant_speed | "
                              "external", choices=("ground_plane", "regressed", "constant_speed",
                                                   "external"))
    speed_prior_mps: float = param(10.0, "constant_speed; the others until their first measurement",
                                   ge=0.0)
    camera_height_m: float = param(1.65, "ground_plane: the camera above the road (KITTI's 1.65 m)",
                                   gt=0.0)
    ground_estimator: str = param("inverse_depth", "ground_plane: how the road is fitted: "
                                  "inverse_depth (a plane in inverse depth, residuals in pixels) | "
                                  "triangulated (a plane through the 3-D points)",
                                  choices=("inverse_depth", "triangulated"))
    ground_min_y: float = param(0.1, "ground_plane: road candidates lie this far below the optical "
                                "axis or more (normalized image y; 0.1: the road within 16.5 m of a "
                                "camera 1.65 m up). Nearer the horizon, kerbs and car sills outnumber "
                                "the road and the fit takes their plane", ge=0.0, lt=1.0)
    road_direct: str = param("first", "ground_plane: align the near road of the two images "
                             "directly (the plane-induced homography's best correlation; "
                             "road_alignment.py): first (the matched road only where it gives "
                             "no fit) | both (the speed filter takes both, each by its sigma) | "
                             "fallback (only where the matched road gives none) | none",
                             choices=("first", "both", "fallback", "none"))
    landmark_scale: bool = param(True, "ground_plane: where no road is fitted, take the length from "
                                 "the points this pair shares with the keyframe's own pair")
    speed_accel_mps2: float = param(4.0, "regressed and ground_plane: the speed filter lets the "
                                    "speed change by this much per second, 1-sigma, m/s^2 (a car "
                                    "2-5; a hand-held or flying camera more)", gt=0.0)
    speed_accel_time_s: float = param(1.0, "regressed and ground_plane: an acceleration persists "
                                      "about this long in the speed filter (s; 0: none is kept, the "
                                      "speed is a random walk), so the speed does not lag a steady "
                                      "acceleration", ge=0.0)
    sigma_rot_deg: float = param(0.5, "1-sigma rotation noise of a relative pose with 100 inliers",
                                 gt=0.0)
    sigma_trans_rel: float = param(0.1, "1-sigma translation noise, as a fraction of the step length",
                                   gt=0.0)
    lost_sigma: float = param(1000.0, "1-sigma (m, rad) reported while tracking is lost", gt=0.0)
    max_gap_s: float = param(1.0, "a longer gap between stamps is a break: nothing is extrapolated "
                             "over it, the frame after it is lost and starts a new keyframe; two frames this far "
                             "back in a row are another stream (a looped bag): a new trajectory", gt=0.0)
    overlap: bool = param(False, "describe the next frame on a second thread while this one is "
                          "solved, in replay and the node (the same poses): sooner where a core is "
                          "free, slower on a loaded one")


@dataclass
class RosConfig:
    """The ROS 2 node's topics, frames and queueing (epigraph_vo.ros)."""

    image_topic: str = param("camera/image_raw", "sensor_msgs/Image in (grey, colour, Bayer, yuv422: data/image_msg.py)",
                             check=_name)
    camera_info_topic: str = param("camera/camera_info", "sensor_msgs/CameraInfo in (K, and the distortion with P)",
                                   check=_name)
    image_transport: str = param("raw", "raw: sensor_msgs/Image on image_topic | compressed: "
                                 "sensor_msgs/CompressedImage (jpeg, png) on image_topic + '/compressed', "
                                 "as image_transport names it", choices=("raw", "compressed"))
    undistort: bool = param(True, "remove the lens distortion camera_info gives (plumb_bob, "
                            "rational_polynomial, equidistant) before matching, as image_proc does; "
                            "false: the images are rectified already")
    odom_topic: str = param("odom", "nav_msgs/Odometry out, one per processed image", check=_name)
    path_topic: str = param("path", "nav_msgs/Path out, the trajectory so far", check=_name)
    odom_frame: str = param("odom", "frame of the published poses (REP-105)", check=_name)
    child_frame: str = param("base_link", "moving frame of the odometry and of the TF", check=_name)
    publish_tf: bool = param(True, "odom -> child_frame on /tf (tf2_ros, else tf2_msgs/TFMessage "
                             "directly)")
    base_to_camera: list = param([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
                                 "child_frame -> camera_optical extrinsic as x y z qw qx qy qz; "
                                 "identity publishes the camera itself", length=7, check=_extrinsic)
    processing_policy: str = param("latest", "latest (live: drop stale frames) | every_frame (bags)",
                                   choices=("latest", "every_frame"))
    speed_topic: str = param("", "odometry.scale_policy external: nav_msgs/Odometry whose twist "
                             "gives the speed; empty = none")
    path_max_length: int = param(10000, "poses kept in nav_msgs/Path", ge=1)
    queue_frames: int = param(100, "every_frame: images waiting at most (10 s at 10 Hz); beyond it the "
                              "oldest is dropped, with a warning", ge=1)
    image_qos_reliability: str = param("best_effort", "image and camera_info subscriptions: best_effort "
                                       "(sensor data) | reliable", choices=("best_effort", "reliable"))
    image_qos_depth: int = param(5, "history depth of the image and camera_info subscriptions", ge=1)
    diagnostics_lost_frames: int = param(5, "/diagnostics is WARN after this many lost frames in a row "
                                         "(N)", ge=1)
    diagnostics_idle_s: float = param(3.0, "/diagnostics is ERROR when no frame was processed for this "
                                      "long, s (T)", gt=0.0)


@dataclass
class BAConfig:
    """Sliding-window bundle adjustment over the last keyframes (epigraph_vo.ba)."""

    enabled: bool = param(False, "refine keyframe poses with local BA (pipeline and node)")
    window: int = param(10, "keyframes per window; the oldest kept one is held by a strong prior", ge=2)
    pixel_sigma: float = param(1.0, "1-sigma keypoint noise, px", gt=0.0)
    huber_k: float = param(2.0, "Huber threshold on the reprojection error, px", gt=0.0)
    max_iterations: int = param(1, "LM iterations per window (a keyframe gets about W over its "
                                "windows)", ge=1)
    relative_error_tol: float = param(1.0e-3, "LM stops when the error falls by less than this share",
                                      gt=0.0)
    relative_pose_sigma: float = param(2.0, "scale on the odometry's relative-pose sigmas "
                                       "(optimistic)", gt=0.0)
    default_rot_sigma_deg: float = param(0.5, "relative poses given without a covariance: rotation",
                                         gt=0.0)
    default_trans_sigma_rel: float = param(0.1, "... and translation, as a fraction of the step length",
                                           gt=0.0)
    anchor_sigma: float = param(1.0e-6, "prior on the oldest kept pose, m and rad (effectively fixed)",
                                gt=0.0)
    anchor_keyframes: int = param(2, "oldest poses held once the window is full (2: landmarks keep "
                                  "scale)", ge=1)
    min_landmarks: int = param(3, "fewer triangulated landmarks skip the window", ge=1)
    min_parallax_deg: float = param(1.0, "a landmark's two most distant rays must differ by this",
                                    ge=0.0)
    reproj_outlier_px: float = param(3.0, "observations beyond this after a solve are rejected", gt=0.0)
    gate_px: float = param(30.0, "... and beyond this under the initial values, before it (gross ones)",
                           gt=0.0)
    resolve_after_rejection: bool = param(False, "re-solve without them at once (else: next window)")
    max_landmarks: int = param(1500, "cap per window, longest tracks first (bounds the solve time)",
                               ge=1)
    track_cell_px: float = param(1.0, "keypoint identity: pixel cell size for chaining tracks", gt=0.0)

    def problems(self) -> dict[str, str]:
        out = {}
        if self.anchor_keyframes >= self.window:
            out["anchor_keyframes"] = f"fewer than ba.window ({self.window})"
        if self.gate_px < self.reproj_outlier_px:
            out["gate_px"] = f"at least ba.reproj_outlier_px ({self.reproj_outlier_px:g})"
        return out


@dataclass
class Config:
    """The pipeline's configuration: what the node, ``replay`` and ``pose`` run."""

    matcher: MatcherConfig = section(MatcherConfig, "keypoint matching")
    graph: GraphConfig = section(GraphConfig, "the epipolar graph (network solver)")
    solver: SolverConfig = section(SolverConfig, "relative-pose solver")
    odometry: OdometryConfig = section(OdometryConfig, "keyframes, scale and tracking loss")
    ros: RosConfig = section(RosConfig, "the ROS 2 node")
    ba: BAConfig = section(BAConfig, "local bundle adjustment")

    def without_car_arc(self) -> "Config":
        """This config for a camera not on a car (hand-held, flying): the car's arc off, both the
        odometry's gate and the consensus' search (``odometry.max_arc_deviation_deg: 90``)."""
        return dataclasses.replace(self, odometry=dataclasses.replace(self.odometry, max_arc_deviation_deg=90.0))

    def problems(self) -> dict[str, str]:
        odo = self.odometry
        if odo.min_inliers > odo.min_matches:
            return {"odometry.min_inliers": f"at most odometry.min_matches ({odo.min_matches})"}
        return {}


# -- training (epigraph_vo.network) ----------------------------------------------------------
# Not part of Config (the node never trains): the root of config/train.yaml is TrainConfig, and
# every checkpoint embeds its NetworkConfig.


@dataclass
class SimulatorConfig:
    """Correspondence simulator (training data without images); embedded by training as data.sim."""

    mode: str = param("kitti", "kitti (car motion, street scene) | general (6-DoF, aerial/handheld) | "
                      "mixed", choices=("kitti", "general", "mixed"))
    general_fraction: float = param(0.3, "mixed mode: share of pairs drawn in the general 6-DoF mode",
                                    ge=0.0, le=1.0)
    image_size: list = param([640, 192], "width height in px", length=2, items=dict(ge=16))
    intrinsics: list = param([], "fx fy cx cy px; empty = KITTI 00's K scaled", length=(0, 4), of=float,
                             check=lambda v: None if len(v) in (0, 4) and not _intrinsics(v)
                             else "fx fy cx cy with fx, fy > 0 (or empty)")
    n_matches: int = param(2000, "correspondences per pair (inliers + outliers)", ge=8)
    outlier_min: float = param(0.0, "outlier ratio is drawn uniformly in [outlier_min, outlier_max]",
                               ge=0.0, lt=1.0)
    outlier_max: float = param(0.9, "set both equal for a fixed ratio", ge=0.0, lt=1.0)
    outlier_mix: list = param([0.4, 0.3, 0.3], "uniform near-miss repeated", length=3,
                              items=dict(ge=0.0),
                              check=lambda v: None if sum(v) > 0 else "three shares, not all zero")
    near_miss_px: list = param([5.0, 40.0], "near-miss offset range, px", length=2, items=dict(ge=0.0),
                               check=_ordered)
    repeat_period_m: list = param([1.5, 4.0], "repeated-structure period", length=2,
                                  items=dict(gt=0.0), check=_ordered)
    pixel_noise_px: list = param([0.5, 1.0], "Gaussian sigma range, px", length=2, items=dict(ge=0.0),
                                 check=_ordered)
    spacings: list = param([1], "frame gaps d; kitti motion scales with d", length=(1, None),
                           items=dict(ge=1))
    forward_m: list = param([0.5, 2.0], "kitti: forward travel per frame", length=2,
                            items=dict(ge=0.0), check=_ordered)
    turn_prob: float = param(0.3, "kitti: share of pairs taken in a turn", ge=0.0, le=1.0)
    yaw_rate_deg: list = param([1.0, 4.0], "kitti: yaw per frame in turns", length=2,
                               items=dict(ge=0.0), check=_ordered)
    straight_yaw_deg: float = param(0.3, "kitti: yaw std per frame on straights", ge=0.0)
    max_yaw_deg: float = param(35.0, "kitti: cap on the yaw of one pair (keeps the views overlapping)",
                               gt=0.0, le=90.0)
    pitch_roll_deg: float = param(0.5, "kitti: std of pitch and roll per pair (suspension)", ge=0.0)
    camera_height_m: float = param(1.65, "kitti: camera above the road (KITTI's)", gt=0.0)
    street_half_width_m: list = param([4.0, 12.0], "kitti: facade distance", length=2,
                                      items=dict(gt=0.0), check=_ordered)
    depth_m: list = param([3.0, 80.0], "depth range of scene points", length=2, items=dict(gt=0.0),
                          check=_ordered)
    clutter_prob: float = param(0.15, "kitti: share of points on occluders (cars, poles) before the "
                                "facade", ge=0.0, le=1.0)
    general_rotation_deg: float = param(30.0, "general: max rotation angle (random axis)", ge=0.0,
                                        le=180.0)
    general_baseline_m: list = param([0.1, 2.0], "general: |t| range", length=2, items=dict(gt=0.0),
                                     check=_ordered)
    conf_inlier: list = param([5.0, 2.0], "Beta(a, b) of inlier conf", length=2, items=dict(gt=0.0))
    conf_outlier: list = param([2.0, 4.0], "Beta(a, b) of outlier conf", length=2, items=dict(gt=0.0))

    def problems(self) -> dict[str, str]:
        if self.outlier_min > self.outlier_max:
            return {"outlier_min": f"at most outlier_max ({self.outlier_max:g})"}
        return {}


@dataclass
class NetworkConfig:
    """The relational pose network's hyperparameters (embedded in every checkpoint)."""

    architecture: str = param("gcn3gat", "gat2gcn | gcn3gat | gin_sumpool | crossgraph",
                              choices=("gat2gcn", "gcn3gat", "gin_sumpool", "crossgraph"))
    head: str = param("nullspace", "regression (the paper's q, t MLPs) | nullspace (weighted 8-point)",
                      choices=("regression", "nullspace"))
    in_features: int = param(15, "node feature width: 6 = [x1_hat; x2_hat]; 9 with "
                             "graph.extra_features; 15 with graph.node_features: residuals",
                             choices=(6, 9, 15))
    inputs: str = param("residuals", "coordinates (the backbone sees every column) | residuals "
                        "(only x1_hat's position and the columns after [x1_hat; x2_hat]; E0 seeds "
                        "the nullspace head) | fit (only the columns after [x1_hat; x2_hat]: each "
                        "match's fit to E0 and E1 and its confidence; E0 seeds the nullspace head)",
                        choices=("coordinates", "residuals", "fit"))
    hidden: int = param(64, "feature width of every layer", ge=1)
    gat_heads: int = param(4, "attention heads of the GAT layer (hidden must divide by it)", ge=1)
    context_tokens: int = param(8, "crossgraph: learned global tokens of the cross-attention", ge=1)
    reweight_iterations: int = param(3, "nullspace: Ranftl-style re-weighting passes after the first",
                                     ge=0)

    def problems(self) -> dict[str, str]:
        if self.hidden % self.gat_heads:
            return {"gat_heads": f"a divisor of network.hidden ({self.hidden})"}
        return {}


@dataclass
class TrainDataConfig:
    """Where training pairs come from: the simulator and/or cached real pairs (cache-pairs)."""

    pairs: int = param(2000, "simulated pairs (train + validation); 0 = cached pairs only", ge=0)
    seed: int = param(11, "simulator stream; < 1000, so that bench-pairs' streams (>= 1000) "
                      "are never trained on",
                      ge=0, lt=1000)
    cache: str = param("", "cached real pairs (.npz file or folder of shards); empty = none")
    graph_cache: str = param("", "folder keeping the built training graphs, reused by runs of the "
                             "same data and graph settings (other architectures); empty = build "
                             "in memory")
    val_fraction: float = param(0.2, "share held out for validation (the paper's 80/20 split)",
                                gt=0.0, lt=1.0)
    inlier_tau: float = param(2.0e-5, "Sampson threshold of the inlier labels under the true E "
                              "(normalized units^2: 1.7 px at f = 370 px)", gt=0.0)
    sim: SimulatorConfig = section(SimulatorConfig, "the correspondence simulator")

    def problems(self) -> dict[str, str]:
        if self.pairs == 0 and not self.cache:
            return {"pairs": "at least 1 when data.cache is empty (no training data otherwise)"}
        return {}


def _multiple_of_16(value: list) -> str | None:
    return None if all(v % 16 == 0 for v in value) else "width and height multiples of 16 (the output stride)"


@dataclass
class RegressorConfig:
    """An image-pair CNN baseline of the paper's comparison (epigraph_vo.regressors)."""

    architecture: str = param("posenet", "posenet | rpnet | rpnet_plus | diffposenet",
                              choices=("posenet", "rpnet", "rpnet_plus", "diffposenet"))
    width: int = param(16, "channels of the backbone's first stage, doubled at each of the next "
                       "three (16: 0.3 M weights per branch)", ge=4)
    input_size: list = param([192, 64], "width height the two images are resized to, px",
                             length=2, items=dict(ge=32), check=_multiple_of_16)
    beta: float = param(1.0, "weight of the quaternion error against the translation error "
                        "(PoseNet's beta)", gt=0.0)
    magnitude_weight: float = param(1.0, "rpnet_plus: weight of the translation-magnitude error (m)",
                                    ge=0.0)


@dataclass
class ImagePairsConfig:
    """Training image pairs of the regressors: KITTI-format sequences with poses (`render`)."""

    sequences: list = param([], "KITTI-format sequence folders ROOT/sequences/XX with "
                            "ROOT/poses/XX.txt", of=str)
    spacings: list = param([1, 5, 10], "frame gaps of the pairs (the paper's 1, 5 and 10)",
                           length=(1, None), items=dict(ge=1))
    max_pairs: int = param(0, "training pairs kept, evenly spread (0 = all)", ge=0)


@dataclass
class TrainConfig:
    """One training run: `epigraph-vo train --config config/train.yaml` (defaults: the paper's)."""

    seed: int = param(7, "torch seed", ge=0)
    epochs: int = param(12, "passes over the training split", ge=1)
    batch_size: int = param(4, "graphs per step (per process under torchrun)", ge=1)
    lr: float = param(1.0e-4, "Adam learning rate (0 leaves the weights as they start)", ge=0.0)
    weight_decay: float = param(0.0, "Adam weight decay", ge=0.0)
    grad_clip: float = param(1.0, "max gradient norm per step (0 = off)", ge=0.0)
    device: str = param("auto", "auto | cpu | cuda | cuda:N (torchrun: cuda:LOCAL_RANK)", check=_device)
    num_threads: int = param(0, "torch CPU threads per process; 0 = torch's default", ge=0)
    lambda_pose: float = param(1.0, "lambda_P on L_q + L_td + L_ts", ge=0.0)
    lambda_F: float = param(1.0, "lambda_F on |E_pr - E_gt|_F", ge=0.0)
    lambda_svd: float = param(0.1, "lambda_SVD on (s1 - s2)^2 + s3^2", ge=0.0)
    lambda_yaw: float = param(1.0, "lambda_psi on the wrapped yaw error (radians)", ge=0.0)
    lambda_inlier: float = param(1.0, "nullspace head: weight of the inlier BCE", ge=0.0)
    scale_loss: str = param("metres", "L_ts: metres (the paper's | |t| - |t_gt| |) | log "
                            "(| log |t| - log |t_gt| |: baselines from 0.05 to 35 m weigh alike)",
                            choices=("metres", "log"))
    init: str = param("", "checkpoint whose weights start the run (fine-tuning); empty = random")
    family: str = param("graph", "graph: the relational network (network, graph, data) | regressor: "
                        "a CNN baseline on image pairs (regressor, images, data.val_fraction)",
                        choices=("graph", "regressor"))
    network: NetworkConfig = section(NetworkConfig, "the network (stored in the checkpoint)")
    graph: GraphConfig = section(GraphConfig, "the epipolar graph it is trained on")
    data: TrainDataConfig = section(TrainDataConfig, "training pairs")
    regressor: RegressorConfig = section(RegressorConfig, "family regressor: the CNN")
    images: ImagePairsConfig = section(ImagePairsConfig, "family regressor: its image pairs")

    def problems(self) -> dict[str, str]:
        if self.family == "regressor":
            if not self.images.sequences:
                return {"images.sequences": "at least one sequence for family: regressor"}
            if self.init:
                return {"init": "empty for family: regressor (no fine-tuning of regressors)"}
            return {}
        if self.graph.node_features == "residuals":
            if self.network.in_features != 15 or self.network.inputs not in ("residuals", "fit"):
                return {"network.in_features": "15, with network.inputs: residuals or fit, for "
                                               "graph.node_features: residuals"}
            return {}
        wanted = 9 if self.graph.extra_features else 6
        if self.network.in_features != wanted:
            return {"network.in_features": f"{wanted} with graph.extra_features: "
                                           f"{str(self.graph.extra_features).lower()}"}
        if self.network.inputs != "coordinates":
            return {"network.inputs": "coordinates, for graph.node_features: coordinates"}
        return {}


# -- evaluation suite (eval-sequence, match-stats, tsne) -------------------------------------
# Not part of Config (the node never evaluates): the root of a suite run's config_used.yaml is
# SuiteConfig, which embeds the pipeline's Config, so `--config DIR/config_used.yaml` reruns it.


@dataclass
class TsneConfig:
    """`epigraph-vo tsne`: which pairs feed the network and how t-SNE lays their embeddings out."""

    spacing: float = param(0.1, "s between the two images of each pair", gt=0.0)
    max_pairs: int = param(60, "pairs along the sequence, evenly spaced (0 = all)", ge=0)
    nodes_per_pair: int = param(64, "node embeddings kept per pair (seeded draw) before t-SNE", ge=1)
    perplexity: float = param(30.0, "t-SNE perplexity (lowered to fit when there are few points)",
                              gt=0.0)
    seed: int = param(0, "node draw and t-SNE initialization", ge=0)
    threads: int = param(1, "OpenMP threads of t-SNE (more oversubscribe shared CPUs); 0 = sklearn's "
                         "own", ge=0)
    regressors: list = param([], "CNN baselines whose embeddings of the same pairs go beside the "
                             "network's (the paper's figure); all = every shipped one", of=str)


@dataclass
class SuiteConfig:
    """One `epigraph-vo eval-sequence` run: what is compared, at which spacings, on what pipeline."""

    spacings: list = param([0.1, 0.5, 1.0], "s between used frames", length=(1, None),
                           items=dict(gt=0.0))
    models: list = param(["all"], "network models; all = every shipped one; empty = none")
    classical: list = param(["ransac", "magsac", "poselib"], "baselines beside them (solver.method "
                            "values)", items=dict(choices=("ransac", "magsac", "poselib")))
    ablation_variants: list = param(["knn", "soft", "mutual", "radius"], "k-NN table: graph variants "
                                    "handed to the ablated network model (graph.variant values)",
                                    items=dict(choices=("knn", "soft", "mutual", "radius")))
    ablation_spacing: float = param(0.1, "s: spacing of the k-NN ablation and of the BA profile", gt=0.0)
    ablation_model: str = param("", "network of the ablation and BA profile; empty = the default one")
    ba_profile: bool = param(True, "also run with ba.enabled and report the BA timing")
    first_samples: int = param(100, "DTE/DRE figure: pairs shown from the start of the sequence", ge=1)
    max_frames: int = param(0, "use only the first N frames of the sequence (0 = all)", ge=0)
    starts: int = param(1, "streams per spacing of d frames, from frames spread over the first d "
                        "(at most d); report.md gives each solver's median over them (one start is "
                        "one draw: a drive's 1.0 s ATE varied 2-10x from start to start)", ge=1)
    match_stats_pairs: int = param(50, "match statistics: pairs sampled per frame separation (0 = all)",
                                   ge=0)
    tsne: TsneConfig = section(TsneConfig, "epigraph-vo tsne")
    pipeline: Config = section(Config, "the pipeline every run uses")


# -- checking values --------------------------------------------------------------------------


def _is_section(value: Any) -> bool:
    return dataclasses.is_dataclass(value)


def _coerce(value: Any, default: Any, path: str) -> Any:
    """Check a YAML/ROS value against the type of its default; ints are accepted for floats."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true/false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: expected an integer, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: expected a number, got {value!r}")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {value!r}")
        return value
    if isinstance(default, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{path}: expected a list, got {value!r}")
        return list(value)
    return value


def _bounds(rules: dict) -> str:
    parts = [f"{op} {rules[key]:g}" for key, op in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))
             if rules.get(key) is not None]
    return " and ".join(parts)


def _allowed(value: Any, rules: dict) -> str | None:
    """What a leaf allows, when ``value`` is not allowed; None when it is."""
    if isinstance(value, list):
        return _allowed_list(value, rules)
    if rules.get("choices") and value not in rules["choices"]:
        return "one of " + ", ".join(str(c) for c in rules["choices"])
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        kind = "an integer" if isinstance(value, int) else "a finite number"
        bounds = _bounds(rules)
        if not math.isfinite(value) or not _within(value, rules):
            return f"{kind} {bounds}".strip()
    check = rules.get("check")
    return check(value) if check else None


def _within(value: float, rules: dict) -> bool:
    return ((rules.get("gt") is None or value > rules["gt"]) and (rules.get("ge") is None or value >= rules["ge"])
            and (rules.get("lt") is None or value < rules["lt"]) and (rules.get("le") is None or value <= rules["le"]))


def _allowed_list(value: list, rules: dict) -> str | None:
    length = rules.get("length")
    if length is not None:
        lo, hi = (length, length) if isinstance(length, int) else length
        if len(value) < lo or (hi is not None and len(value) > hi):
            count = f"{lo}" if lo == hi else f"at least {lo}" if hi is None else f"{lo} to {hi}"
            return f"a list of {count} values"
    item_rules = rules.get("items") or {}
    for item in value:
        if isinstance(item, (list, dict)):
            return "a flat list of values"
        if isinstance(item, (int, float)) and not isinstance(item, bool) and not math.isfinite(item):
            return "a list of finite numbers"
        why = _allowed(item, item_rules) if item_rules else None
        if why:
            return f"a list whose items are each {why}"
    check = rules.get("check")
    return check(value) if check else None


def _coerce_items(value: list, of: type | None, path: str) -> list:
    """A list's items as its item type: ints are accepted for floats, nothing else is converted."""
    if of is None:
        return value
    out = []
    for item in value:
        number = isinstance(item, (int, float)) and not isinstance(item, bool)
        if of is float and number:
            out.append(float(item))
        elif of is int and number and isinstance(item, int):
            out.append(item)
        elif of is str and isinstance(item, str):
            out.append(item)
        else:
            kind = {float: "numbers", int: "integers", str: "strings"}.get(of, of.__name__)
            raise ConfigError(f"{path}: expected a list whose items are each {kind}, got {value!r}")
    return out


def _checked_leaf(value: Any, default: Any, f: dataclasses.Field, path: str) -> Any:
    rules = f.metadata.get("rules", {})
    value = _coerce(value, default, path)
    if isinstance(value, list):
        value = _coerce_items(value, rules.get("of"), path)
    why = _allowed(value, rules)
    if why:
        raise ConfigError(f"{path}: expected {why}, got {value!r}")
    return value


def _check_section(obj: Any, prefix: str) -> None:
    problems = obj.problems() if hasattr(obj, "problems") else {}
    for key, why in problems.items():
        raise ConfigError(f"{prefix}{key}: expected {why}, got {_get(obj, key)!r}")


def _get(obj: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


# -- loading and merging ----------------------------------------------------------------------


RENAMED = {  # keys of earlier versions -> what became of them, for the unknown-key error
    "solver.ransac_threshold_px": "renamed solver.threshold_px",
    "solver.ransac_confidence": "renamed solver.confidence",
    "matcher.loftr_max_side": "renamed matcher.max_side",
    "torch_threads": "renamed pipeline.solver.torch_threads",
    "odometry.speed_smoothing": "replaced by odometry.speed_accel_mps2, the speed Kalman filter's "
                                "1-sigma acceleration in m/s^2 (not a low-pass factor)",
}


def _merge(obj: Any, updates: Any, prefix: str = "") -> Any:
    if not isinstance(updates, dict):
        raise ConfigError(f"{prefix.rstrip('.') or 'config'}: expected a mapping of keys, got {updates!r}")
    fields = {f.name: f for f in dataclasses.fields(obj)}
    changes = {}
    for key, value in updates.items():
        path = f"{prefix}{key}"
        if key not in fields:
            hint = RENAMED[path] if path in RENAMED else f"known: {', '.join(sorted(fields))}"
            raise ConfigError(f"unknown config key '{path}' ({hint})")
        current = getattr(obj, key)
        if _is_section(current):
            changes[key] = _merge(current, value, prefix=f"{path}.")
        else:
            changes[key] = _checked_leaf(value, current, fields[key], path)
    merged = dataclasses.replace(obj, **changes)
    _check_section(merged, prefix)
    return merged


def _unwrap_ros(data: dict) -> dict:
    """Accept `node: {ros__parameters: {...}}` files; several node blocks are merged in order."""
    if not any(isinstance(v, dict) and "ros__parameters" in v for v in data.values()):
        return data
    merged: dict = {}
    for name, block in data.items():
        params = block.get("ros__parameters") if isinstance(block, dict) else None
        if params is None:
            params = {}
        if not isinstance(params, dict):
            raise ConfigError(f"{name}.ros__parameters: expected a mapping of keys, got {params!r}")
        stray = [str(k) for k in block if k != "ros__parameters"] if isinstance(block, dict) else []
        if stray:  # keys indented one level too little would otherwise be dropped without a word
            raise ConfigError(f"{name}: {', '.join(stray)} beside ros__parameters, where nothing is "
                              "read; indent them under ros__parameters")
        params = {k: v for k, v in params.items() if k != "use_sim_time"}
        _deep_update(merged, unflatten(params))
    return merged


def _deep_update(into: dict, new: dict) -> None:
    for key, value in new.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _deep_update(into[key], value)
        else:
            into[key] = value


def unflatten(flat: dict) -> dict:
    """`{'a.b': 1}` -> `{'a': {'b': 1}}`; nested dicts pass through."""
    out: dict = {}
    for key, value in flat.items():
        parts = str(key).split(".")
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{key}: '{part}' is a value, not a section")
        if isinstance(value, dict):
            _deep_update(node.setdefault(parts[-1], {}), unflatten(value))
        else:
            node[parts[-1]] = value
    return out


def parse_overrides(items: list[str], flag: str = "--set") -> dict:
    """``["a.b=1", "c=x", "d=[1, 2]"]`` -> ``{"a.b": 1, "c": "x", "d": [1, 2]}``: command-line
    overrides, values read as YAML (numbers first: YAML 1.1 reads ``1e-3`` as a string)."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{flag} expects KEY=VALUE, got '{item}'")
        out[key.strip()] = _scalar(value, f"{flag} {key.strip()}")
    return out


def _scalar(text: str, where: str):
    for number in (int, float):
        try:
            return number(text)
        except ValueError:
            pass
    try:
        return yaml.safe_load(text) if text else ""
    except yaml.YAMLError:
        raise ConfigError(f"{where}: not a YAML value: '{text}'") from None


def read_yaml(path: str | os.PathLike) -> dict:
    """A config file's mapping (``{}`` for an empty file); one-line errors for the rest."""
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{p}: is a folder, not a config file")
    try:
        data = yaml.safe_load(p.read_text())
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read config ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: not a text file (a config is YAML)") from None
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        raise ConfigError(f"{p}{'' if line is None else f':{line + 1}'}: not valid YAML") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a mapping of config keys, got a {type(data).__name__}")
    return data


def _load(root: Any, path, overrides: dict | None, wrap: Callable[[dict], dict] = lambda d: d):
    cfg = root
    if path:
        data = read_yaml(path)
        try:
            cfg = _merge(cfg, unflatten(wrap(_unwrap_ros(data))))
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from None
    return _merge(cfg, unflatten(_unwrap_ros(overrides or {})))


def from_dict(data: dict | None, base: Any = None) -> Any:
    """A config from nested (or dotted) keys on top of ``base`` (default: the pipeline defaults);
    ``base`` may be any section (``SimulatorConfig()``)."""
    return _merge(base if base is not None else Config(), unflatten(_unwrap_ros(data or {})))


def load(path: str | os.PathLike | None, overrides: dict | None = None) -> Config:
    """Load a pipeline config file (plain or ROS parameter file), then apply dotted overrides."""
    return _load(Config(), path, overrides)


def load_train(path: str | os.PathLike | None, overrides: dict | None = None) -> TrainConfig:
    """Load a training config (YAML, nested or dotted keys), then apply dotted overrides."""
    return _load(TrainConfig(), path, overrides)


def load_suite(path: str | os.PathLike | None, overrides: dict | None = None) -> SuiteConfig:
    """Load a suite config, then apply dotted overrides.

    A file whose top-level keys are all pipeline sections (``config/vo.yaml``, a replay's
    ``config_used.yaml``, a ROS parameter file) is taken as ``pipeline``.
    """
    sections = {f.name for f in dataclasses.fields(Config)}
    return _load(SuiteConfig(), path, overrides,
                 wrap=lambda d: {"pipeline": d} if d and set(d) <= sections else d)


# -- writing ----------------------------------------------------------------------------------


def to_dict(cfg: Any) -> dict:
    return dataclasses.asdict(cfg)


def flatten(cfg: Any, prefix: str = "") -> dict[str, Any]:
    """Leaves by dotted path: the ROS parameter names and their defaults."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if _is_section(value):
            out.update(flatten(value, prefix=f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = value
    return out


def docs(cfg: Any = None, prefix: str = "") -> dict[str, str]:
    """Dotted path -> the one-line comment of each leaf (the ROS parameter descriptions)."""
    cfg = cfg if cfg is not None else Config()
    out: dict[str, str] = {}
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if _is_section(value):
            out.update(docs(value, prefix=f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = f.metadata.get("doc", "")
    return out


def save(cfg: Any, path: str | os.PathLike) -> None:
    """Write the config as plain nested YAML, atomically (temporary name, then rename)."""
    atomic_write_text(Path(path), yaml.safe_dump(to_dict(cfg), sort_keys=False))


def _yaml_value(value: Any) -> str:
    text = yaml.safe_dump(value, default_flow_style=True).strip()
    return text.removesuffix("\n...").removesuffix("...").strip()


def render_section(cfg: Any, indent: str = "") -> str:
    """A config (or a section of one) as YAML with every key's comment, nested sections indented."""
    lines = []
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        note = f"  # {f.metadata['doc']}" if f.metadata.get("doc") else ""
        if _is_section(value):
            lines.append(f"{indent}{f.name}:{note}")
            lines.append(render_section(value, indent + "  ").rstrip("\n"))
        else:
            lines.append(f"{indent}{f.name}: {_yaml_value(value)}{note}")
    return "\n".join(lines) + "\n"


def render_yaml(cfg: Config, ros: bool = False) -> str:
    """The config as commented YAML; ``ros=True`` wraps it as a ROS 2 parameter file for any node."""
    head = "# Generated by `epigraph-vo config%s`; definitions in epigraph_vo/config.py." % (
        " --ros" if ros else "")
    if not ros:
        return head + "\n" + render_section(cfg)
    return "\n".join([head, "/**:", "  ros__parameters:", render_section(cfg, "    ").rstrip("\n")]) + "\n"


def field_types() -> dict[str, Any]:
    """Dotted path -> Python type of each leaf (what the ROS node declares)."""
    return {k: type(v) for k, v in flatten(Config()).items()}


__all__ = [
    "Config", "ConfigError", "MatcherConfig", "GraphConfig", "SolverConfig", "OdometryConfig",
    "RosConfig", "BAConfig", "SimulatorConfig", "NetworkConfig", "TrainDataConfig", "RegressorConfig", "ImagePairsConfig",
    "TrainConfig",
    "SuiteConfig", "TsneConfig", "param", "section",
    "load", "load_train", "load_suite", "from_dict", "read_yaml", "to_dict", "flatten", "unflatten",
    "docs", "save", "render_section", "render_yaml", "parse_overrides", "field_types",
]
