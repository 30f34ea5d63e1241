"""The one typed configuration of epigraph_vo.

Every tunable parameter is defined here, once, with its default and a comment. The YAML files in
``config/``, the CLI's ``--config`` and the ROS node's declared parameters all come from these
dataclasses: the node declares one ROS parameter per leaf, named by its dotted path
(``matcher.name``, ``graph.k``), so ROS parameter names mirror the nested keys.

Unknown keys are rejected with the dotted path that was wrong, so a typo never silently falls back
to a default.

A file may be plain nested YAML, or a ROS 2 parameter file (``node_name: ros__parameters: ...``,
including the ``/**`` wildcard); both give the same config.
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from epigraph_vo.errors import EpigraphError
from epigraph_vo.files import atomic_write_text


class ConfigError(EpigraphError):
    """A config file or override that does not fit the schema."""


@dataclass
class MatcherConfig:
    name: str = "sift"  # sift (offline default) | loftr (the paper's) | xfeat
    max_matches: int = 6000  # cap on matches per pair (the paper keeps up to 6000)
    device: str = "auto"  # auto | cpu | cuda | cuda:N
    sift_features: int = 4000  # SIFT keypoints detected per frame
    sift_ratio: float = 0.8  # Lowe's ratio test threshold
    sift_mutual: bool = False  # also require the reverse match to agree
    sift_search: str = "bf"  # bf (exact) | flann (approximate kd-trees: pays off at thousands of keypoints)
    loftr_pretrained: str = "outdoor"  # outdoor | indoor (kornia's pretrained sets)
    loftr_weights: str = ""  # local checkpoint path; empty = kornia's download where online
    loftr_fp16: bool = True  # half precision on CUDA
    loftr_max_side: int = 1024  # resize so the longer side is at most this (0 = keep; always x8)
    loftr_threshold: float = 0.2  # LoFTR coarse match score threshold (kornia's default)
    cache_frames: int = 4  # frames whose features are kept for reuse across pairs (LRU)
    xfeat_top_k: int = 4096  # XFeat* keypoints per frame


@dataclass
class GraphConfig:
    k: int = 6  # neighbours per node in image 1 (the paper's k)
    variant: str = "knn"  # knn | soft | mutual | radius (the paper's ablation)
    radius: float = 0.05  # radius variant: neighbourhood in normalized image-1 coordinates
    soft_sigma: float = 0.02  # soft variant: Gaussian width of edge weights (normalized coords)
    tau: float = 1.0e-4  # Sampson threshold that keeps a node in the epipolar graph
    e0_method: str = "ransac"  # eight_point (top-confidence matches) | ransac (short RANSAC)
    e0_top: int = 64  # eight_point: number of highest-confidence matches used
    e0_iterations: int = 64  # ransac: hypotheses drawn for E0
    min_nodes: int = 16  # fewer nodes after pruning triggers the documented fallback
    extra_features: bool = False  # append confidence and flow to the 6-D node features
    radius_max_neighbors: int = 32  # radius variant: cap on neighbours per node (bounds memory)
    e0_seed: int = 0  # ransac: seed of the minimal-sample draws (reproducible graphs)
    e0_pool: int = 256  # ransac: draw minimal samples from this many most confident matches (0 = all)


@dataclass
class SolverConfig:
    method: str = "network"  # ransac | magsac | network (default: the shipped network, MODEL_CARD.md)
    ransac_threshold_px: float = 1.0  # classical solvers: inlier threshold in pixels
    ransac_confidence: float = 0.999  # classical solvers: RANSAC confidence
    model: str = ""  # network: shipped model name; empty = the benchmark winner
    torch_threads: int = 1  # network: torch CPU threads (more oversubscribe a small CPU); 0 = torch's
    refine_kernel_px: float = 0.5  # network nullspace head: kernel scale of its Sampson refinement; 0 = off


@dataclass
class OdometryConfig:
    keyframe_buffer: int = 10  # keyframes kept (the BA window reads from them)
    kf_min_parallax_px: float = 12.0  # new keyframe once the median inlier flow exceeds this
    kf_min_inlier_ratio: float = 0.5  # ... or once inliers fall below this share of the keyframe's
    kf_max_gap: int = 5  # ... or after this many frames since the keyframe
    min_matches: int = 30  # fewer matches than this means tracking is lost for the frame
    min_inliers: int = 20  # fewer solver inliers than this means tracking is lost
    scale_policy: str = "ground_plane"  # ground_plane | regressed (network) | constant_speed | external
    speed_prior_mps: float = 10.0  # constant_speed; the others until their first measurement
    camera_height_m: float = 1.65  # ground_plane: the camera above the road (KITTI's 1.65 m)
    speed_smoothing: float = 0.5  # low-pass on measured speed: new = a * old + (1 - a) * measured
    sigma_rot_deg: float = 0.5  # 1-sigma rotation noise of a relative pose with 100 inliers
    sigma_trans_rel: float = 0.1  # 1-sigma translation noise, as a fraction of the step length
    lost_sigma: float = 1000.0  # 1-sigma (m, rad) reported while tracking is lost


@dataclass
class RosConfig:
    image_topic: str = "camera/image_raw"
    camera_info_topic: str = "camera/camera_info"
    odom_topic: str = "odom"
    path_topic: str = "path"
    odom_frame: str = "odom"
    child_frame: str = "base_link"
    publish_tf: bool = True  # odom -> child_frame via tf2_ros where it is installed
    # base_link -> camera_optical extrinsic as x y z qw qx qy qz; identity publishes the camera itself
    base_to_camera: list = field(default_factory=lambda: [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    processing_policy: str = "latest"  # latest (live: drop stale frames) | every_frame (bags)
    speed_topic: str = ""  # odometry.scale_policy external: nav_msgs/Odometry whose twist gives the speed
    path_max_length: int = 10000  # poses kept in nav_msgs/Path


@dataclass
class SimulatorConfig:
    """Correspondence simulator (training data without images); embedded by training as data.sim."""

    mode: str = "kitti"  # kitti (car motion, street scene) | general (6-DoF, aerial/handheld) | mixed
    general_fraction: float = 0.3  # mixed mode: share of pairs drawn in the general 6-DoF mode
    image_size: list = field(default_factory=lambda: [640, 192])  # width height in px
    intrinsics: list = field(default_factory=list)  # fx fy cx cy px; empty = KITTI 00's K scaled
    n_matches: int = 2000  # correspondences per pair (inliers + outliers)
    outlier_min: float = 0.0  # outlier ratio is drawn uniformly in [outlier_min, outlier_max]
    outlier_max: float = 0.9  # set both equal for a fixed ratio
    outlier_mix: list = field(default_factory=lambda: [0.4, 0.3, 0.3])  # uniform near-miss repeated
    near_miss_px: list = field(default_factory=lambda: [5.0, 40.0])  # near-miss offset range, px
    repeat_period_m: list = field(default_factory=lambda: [1.5, 4.0])  # repeated-structure period
    pixel_noise_px: list = field(default_factory=lambda: [0.5, 1.0])  # Gaussian sigma range, px
    spacings: list = field(default_factory=lambda: [1])  # frame gaps d; kitti motion scales with d
    forward_m: list = field(default_factory=lambda: [0.5, 2.0])  # kitti: forward travel per frame
    turn_prob: float = 0.3  # kitti: share of pairs taken in a turn
    yaw_rate_deg: list = field(default_factory=lambda: [1.0, 4.0])  # kitti: yaw per frame in turns
    straight_yaw_deg: float = 0.3  # kitti: yaw std per frame on straights
    max_yaw_deg: float = 35.0  # kitti: cap on the yaw of one pair (keeps the views overlapping)
    pitch_roll_deg: float = 0.5  # kitti: std of pitch and roll per pair (suspension)
    camera_height_m: float = 1.65  # kitti: camera above the road (KITTI's)
    street_half_width_m: list = field(default_factory=lambda: [4.0, 12.0])  # kitti: facade distance
    depth_m: list = field(default_factory=lambda: [3.0, 80.0])  # depth range of scene points
    clutter_prob: float = 0.15  # kitti: share of points on occluders (cars, poles) before the facade
    general_rotation_deg: float = 30.0  # general: max rotation angle (random axis)
    general_baseline_m: list = field(default_factory=lambda: [0.1, 2.0])  # general: |t| range
    conf_inlier: list = field(default_factory=lambda: [5.0, 2.0])  # Beta(a, b) of inlier conf
    conf_outlier: list = field(default_factory=lambda: [2.0, 4.0])  # Beta(a, b) of outlier conf


# -- network and training (epigraph_vo.network) ------------------------------------------------
# Not part of Config (the node never trains): the root of config/train.yaml is TrainConfig, and
# every checkpoint embeds its NetworkConfig.


@dataclass
class NetworkConfig:
    """The relational pose network's hyperparameters (embedded in every checkpoint)."""

    architecture: str = "gcn3gat"  # gat2gcn | gcn3gat | gin_sumpool | crossgraph
    head: str = "nullspace"  # regression (the paper's q, t MLPs) | nullspace (weighted 8-point)
    in_features: int = 6  # node feature width: 6 = [x1_hat; x2_hat]; 9 with graph.extra_features
    hidden: int = 64  # feature width of every layer
    gat_heads: int = 4  # attention heads of the GAT layer (hidden must divide by it)
    context_tokens: int = 8  # crossgraph: learned global tokens of the cross-attention
    reweight_iterations: int = 3  # nullspace: Ranftl-style re-weighting passes after the first


@dataclass
class TrainDataConfig:
    """Where training pairs come from: the simulator and/or cached real pairs (cache-pairs)."""

    pairs: int = 2000  # simulated pairs (train + validation); 0 = cached pairs only
    seed: int = 11  # simulator stream; training seeds stay < 1000, bench-pairs uses others
    cache: str = ""  # cached real pairs (.npz file or folder of shards); empty = none
    val_fraction: float = 0.2  # share held out for validation (the paper's 80/20 split)
    inlier_tau: float = 2.0e-5  # Sampson threshold of the inlier labels under the true E (normalized units^2: 1.7 px at f = 370 px)
    sim: SimulatorConfig = field(default_factory=SimulatorConfig)


@dataclass
class TrainConfig:
    """One training run: `epigraph-vo train --config config/train.yaml` (defaults: the paper's)."""

    seed: int = 7  # torch seed (< 1000)
    epochs: int = 12  # passes over the training split
    batch_size: int = 4  # graphs per step (per process under torchrun)
    lr: float = 1.0e-4  # Adam learning rate
    weight_decay: float = 0.0  # Adam weight decay
    grad_clip: float = 1.0  # max gradient norm per step (0 = off)
    device: str = "auto"  # auto | cpu | cuda | cuda:N (torchrun: cuda:LOCAL_RANK)
    num_threads: int = 0  # torch CPU threads per process; 0 = torch's default
    lambda_pose: float = 1.0  # lambda_P on L_q + L_td + L_ts
    lambda_F: float = 1.0  # lambda_F on |E_pr - E_gt|_F
    lambda_svd: float = 0.1  # lambda_SVD on (s1 - s2)^2 + s3^2
    lambda_yaw: float = 1.0  # lambda_psi on the wrapped yaw error (radians)
    lambda_inlier: float = 1.0  # nullspace head: weight of the inlier BCE
    init: str = ""  # checkpoint whose weights start the run (fine-tuning); empty = random
    network: NetworkConfig = field(default_factory=NetworkConfig)
    graph: GraphConfig = field(default_factory=GraphConfig)
    data: TrainDataConfig = field(default_factory=TrainDataConfig)


def load_train(path: str | os.PathLike | None, overrides: dict | None = None) -> TrainConfig:
    """Load a training config (YAML, nested or dotted keys), then apply dotted overrides."""
    cfg = TrainConfig()
    if path:
        p = Path(path)
        try:
            cfg = from_dict(_read_yaml(p), cfg)
        except ConfigError as exc:
            raise ConfigError(f"{p}: {exc}") from None
    return from_dict(overrides or {}, cfg)


def _read_yaml(p: Path) -> dict:
    try:
        return yaml.safe_load(p.read_text()) or {}
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read config ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        raise ConfigError(f"{p}{'' if line is None else f':{line + 1}'}: not valid YAML") from None


def render_train_yaml(cfg: Any, indent: str = "") -> str:
    """A (nested) config section as commented YAML: every key, with its comment from this file."""
    comments = _field_comments(type(cfg))
    lines = []
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        note = f"  # {comments[f.name]}" if f.name in comments else ""
        if _is_section(value):
            lines.append(f"{indent}{f.name}:{note}")
            lines.append(render_train_yaml(value, indent + "  ").rstrip("\n"))
            continue
        text = yaml.safe_dump(value, default_flow_style=True).strip()
        text = text.removesuffix("\n...").removesuffix("...").strip()
        lines.append(f"{indent}{f.name}: {text}{note}")
    return "\n".join(lines) + "\n"


@dataclass
class BAConfig:
    """Sliding-window bundle adjustment over the last keyframes (epigraph_vo.ba)."""

    enabled: bool = False  # refine keyframe poses with local BA (pipeline and node)
    window: int = 10  # keyframes per window; the oldest kept one is held by a strong prior
    pixel_sigma: float = 1.0  # 1-sigma keypoint noise, px
    huber_k: float = 2.0  # Huber threshold on the reprojection error, px
    max_iterations: int = 1  # LM iterations per window (a keyframe gets about W over its windows)
    relative_error_tol: float = 1.0e-3  # LM stops when the error falls by less than this share
    relative_pose_sigma: float = 2.0  # scale on the odometry's relative-pose sigmas (optimistic)
    default_rot_sigma_deg: float = 0.5  # relative poses given without a covariance: rotation
    default_trans_sigma_rel: float = 0.1  # ... and translation, as a fraction of the step length
    anchor_sigma: float = 1.0e-6  # prior on the oldest kept pose, m and rad (effectively fixed)
    anchor_keyframes: int = 2  # oldest poses held once the window is full (2: landmarks keep scale)
    min_landmarks: int = 3  # fewer triangulated landmarks skip the window
    min_parallax_deg: float = 1.0  # a landmark's two most distant rays must differ by this
    reproj_outlier_px: float = 3.0  # observations beyond this after a solve are rejected
    gate_px: float = 30.0  # ... and beyond this under the initial values, before it (gross ones)
    resolve_after_rejection: bool = False  # re-solve without them at once (else: next window)
    max_landmarks: int = 1500  # cap per window, longest tracks first (bounds the solve time)
    track_cell_px: float = 1.0  # keypoint identity: pixel cell size for chaining tracks


@dataclass
class Config:
    matcher: MatcherConfig = field(default_factory=MatcherConfig)
    graph: GraphConfig = field(default_factory=GraphConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)
    odometry: OdometryConfig = field(default_factory=OdometryConfig)
    ros: RosConfig = field(default_factory=RosConfig)
    ba: BAConfig = field(default_factory=BAConfig)


# -- evaluation suite (eval-sequence, match-stats, tsne) ---------------------------------------
# Not part of Config (the node never evaluates): the root of a suite run's config_used.yaml is
# SuiteConfig, which embeds the pipeline's Config, so `--config DIR/config_used.yaml` reruns it.


@dataclass
class TsneConfig:
    """`epigraph-vo tsne`: which pairs feed the network and how t-SNE lays their embeddings out."""

    spacing: float = 0.1  # s between the two images of each pair
    max_pairs: int = 60  # pairs along the sequence, evenly spaced
    nodes_per_pair: int = 64  # node embeddings kept per pair (seeded draw) before t-SNE
    perplexity: float = 30.0  # t-SNE perplexity (lowered to fit when there are few points)
    seed: int = 0  # node draw and t-SNE initialization
    threads: int = 1  # OpenMP threads of t-SNE (more oversubscribe shared CPUs); 0 = sklearn's own


@dataclass
class SuiteConfig:
    """One `epigraph-vo eval-sequence` run: what is compared, at which spacings, on what pipeline."""

    spacings: list = field(default_factory=lambda: [0.1, 0.5, 1.0])  # s between used frames
    models: list = field(default_factory=lambda: ["all"])  # network models; all = every shipped one
    classical: list = field(default_factory=lambda: ["ransac", "magsac"])  # baselines beside them
    # k-NN table: graph variants handed to the ablated network model (graph.variant values)
    ablation_variants: list = field(default_factory=lambda: ["knn", "soft", "mutual", "radius"])
    ablation_spacing: float = 0.1  # s: spacing of the k-NN ablation and of the BA profile
    ablation_model: str = ""  # network of the ablation and BA profile; empty = the default one
    ba_profile: bool = True  # also run with ba.enabled and report the BA timing
    first_samples: int = 100  # DTE/DRE figure: pairs shown from the start of the sequence
    max_frames: int = 0  # use only the first N frames of the sequence (0 = all)
    match_stats_pairs: int = 50  # match statistics: pairs sampled per frame separation
    torch_threads: int = 1  # torch CPU threads for the network (more oversubscribe shared CPUs); 0 = torch's
    tsne: TsneConfig = field(default_factory=TsneConfig)
    pipeline: Config = field(default_factory=Config)


def load_suite(path: str | os.PathLike | None, overrides: dict | None = None) -> SuiteConfig:
    """Load a suite config, then apply dotted overrides.

    A file whose top-level keys are all pipeline sections (``config/vo.yaml``, a replay's
    ``config_used.yaml``, a ROS parameter file) is taken as ``pipeline``.
    """
    cfg = SuiteConfig()
    if path:
        p = Path(path)
        data = _unwrap_ros(_read_yaml(p))
        sections = {f.name for f in dataclasses.fields(Config)}
        if data and set(data) <= sections:
            data = {"pipeline": data}
        try:
            cfg = from_dict(data, cfg)
        except ConfigError as exc:
            raise ConfigError(f"{p}: {exc}") from None
    return from_dict(overrides or {}, cfg)


# ---------------------------------------------------------------------------------------------
# Loading, merging, flattening


def _is_section(tp: Any) -> bool:
    return dataclasses.is_dataclass(tp)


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


def _merge(obj: Any, updates: dict, prefix: str = "") -> Any:
    if not isinstance(updates, dict):
        raise ConfigError(f"{prefix or 'config'}: expected a mapping, got {updates!r}")
    known = {f.name: f for f in dataclasses.fields(obj)}
    changes = {}
    for key, value in updates.items():
        path = f"{prefix}{key}"
        if key not in known:
            raise ConfigError(f"unknown config key '{path}' (known: {', '.join(sorted(known))})")
        current = getattr(obj, key)
        if _is_section(current):
            changes[key] = _merge(current, value, prefix=f"{path}.")
        else:
            changes[key] = _coerce(value, current, path)
    return dataclasses.replace(obj, **changes)


def _unwrap_ros(data: dict) -> dict:
    """Accept `node: {ros__parameters: {...}}` files; several node blocks are merged in order."""
    if not any(isinstance(v, dict) and "ros__parameters" in v for v in data.values()):
        return data
    merged: dict = {}
    for block in data.values():
        params = block.get("ros__parameters", {}) if isinstance(block, dict) else {}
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


def from_dict(data: dict | None, base: Config | None = None) -> Config:
    """A config from nested (or dotted) keys on top of ``base`` (default: the defaults)."""
    return _merge(base or Config(), unflatten(_unwrap_ros(data or {})))


def load(path: str | os.PathLike | None, overrides: dict | None = None) -> Config:
    """Load a YAML config file (plain or ROS parameter file), then apply dotted overrides."""
    cfg = Config()
    if path:
        p = Path(path)
        try:
            data = yaml.safe_load(p.read_text()) or {}
        except OSError as exc:
            raise ConfigError(f"{p}: cannot read config ({exc.strerror})") from None
        except yaml.YAMLError as exc:
            line = getattr(getattr(exc, "problem_mark", None), "line", None)
            where = f":{line + 1}" if line is not None else ""
            raise ConfigError(f"{p}{where}: not valid YAML") from None
        try:
            cfg = from_dict(data, cfg)
        except ConfigError as exc:
            raise ConfigError(f"{p}: {exc}") from None
    return from_dict(overrides or {}, cfg)


def to_dict(cfg: Config) -> dict:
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


def save(cfg: Config, path: str | os.PathLike) -> None:
    """Write the config as plain nested YAML, atomically (temporary name, then rename)."""
    atomic_write_text(Path(path), yaml.safe_dump(to_dict(cfg), sort_keys=False))


def _field_comments(section_type: type) -> dict[str, str]:
    """The trailing ``# comment`` of each field in a section's source: the parameter's doc."""
    import inspect
    import re

    comments = {}
    for line in inspect.getsource(section_type).splitlines():
        match = re.match(r"\s+(\w+): [^#]*#\s*(.*)$", line)
        if match:
            comments[match.group(1)] = match.group(2).strip()
    return comments


def render_yaml(cfg: Config, ros: bool = False) -> str:
    """The config as commented YAML; ``ros=True`` wraps it as a ROS 2 parameter file for any node."""
    indent = "    " if ros else ""
    lines = ["# Generated by `epigraph-vo config%s`; definitions in epigraph_vo/config.py." % (" --ros" if ros else "")]
    if ros:
        lines += ["/**:", "  ros__parameters:"]
    for f in dataclasses.fields(cfg):
        section = getattr(cfg, f.name)
        comments = _field_comments(type(section))
        lines.append(f"{indent}{f.name}:")
        for leaf in dataclasses.fields(section):
            value = yaml.safe_dump(getattr(section, leaf.name), default_flow_style=True).strip()
            value = value.removesuffix("\n...").removesuffix("...").strip()
            note = f"  # {comments[leaf.name]}" if leaf.name in comments else ""
            lines.append(f"{indent}  {leaf.name}: {value}{note}")
    return "\n".join(lines) + "\n"


def field_types() -> dict[str, Any]:
    """Dotted path -> Python type of each leaf (what the ROS node declares)."""
    return {k: type(v) for k, v in flatten(Config()).items()}


__all__ = [
    "Config", "ConfigError", "MatcherConfig", "GraphConfig", "SolverConfig", "OdometryConfig",
    "RosConfig",
    "SimulatorConfig",
    "BAConfig",
    "SuiteConfig", "TsneConfig", "load_suite",
    "load", "from_dict", "to_dict", "flatten", "unflatten", "save", "render_yaml", "parse_overrides",
    "field_types",
]
