"""The typed config: defaults, ROS parameter files, dotted overrides, and rejection of unknown keys."""
import re

import pytest
import yaml

from epigraph_vo import config
from epigraph_vo.config import ConfigError


def test_plain_and_ros_parameter_files_give_the_same_config(tmp_path):
    plain = tmp_path / "plain.yaml"
    plain.write_text(yaml.safe_dump({"matcher": {"name": "loftr"}, "graph": {"k": 8}}))
    ros = tmp_path / "ros.yaml"
    ros.write_text(yaml.safe_dump({"/**": {"ros__parameters": {
        "use_sim_time": True, "matcher": {"name": "loftr"}, "graph.k": 8}}}))
    a, b = config.load(plain), config.load(ros)
    assert a == b
    assert a.matcher.name == "loftr" and a.graph.k == 8 and a.graph.tau == 1.0


def test_unknown_keys_and_wrong_types_name_the_path(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("graph:\n  kk: 3\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: unknown config key 'graph.kk'"):
        config.load(bad)
    with pytest.raises(ConfigError, match="graph.k: expected an integer"):
        config.from_dict({"graph": {"k": "six"}})
    with pytest.raises(ConfigError, match="expected true/false"):
        config.from_dict({"matcher.sift_mutual": 1})
    broken = tmp_path / "broken.yaml"
    broken.write_text("graph: [1, 2\n")
    with pytest.raises(ConfigError, match="broken.yaml:.*not valid YAML"):
        config.load(broken)
    with pytest.raises(ConfigError, match="cannot read config"):
        config.load(tmp_path / "missing.yaml")


@pytest.mark.parametrize("old, now", [("solver.ransac_threshold_px", "renamed solver.threshold_px"),
                                      ("solver.ransac_confidence", "renamed solver.confidence"),
                                      ("odometry.speed_smoothing", "replaced by odometry.speed_accel_mps2")])
def test_a_key_of_an_earlier_version_says_what_became_of_it(old, now):
    with pytest.raises(ConfigError, match=rf"unknown config key '{old}' \({now}"):
        config.from_dict({old: 0.5})


def test_ints_are_accepted_for_floats_and_overrides_apply_last(tmp_path):
    cfg = config.load(None, overrides={"graph.tau": 1, "graph": {"k": 4}})
    assert cfg.graph.tau == 1.0 and isinstance(cfg.graph.tau, float) and cfg.graph.k == 4


def test_flatten_unflatten_and_save_round_trip(tmp_path):
    cfg = config.from_dict({"solver.method": "ransac"})
    flat = config.flatten(cfg)
    assert flat["solver.method"] == "ransac" and "ros.image_topic" in flat
    assert config.from_dict(config.unflatten(flat)) == cfg
    out = tmp_path / "used.yaml"
    config.save(cfg, out)
    assert config.load(out) == cfg
    assert [p.name for p in tmp_path.iterdir()] == ["used.yaml"]  # no temporary left behind


def test_shipped_config_files_load():
    from pathlib import Path
    for path in sorted((Path(__file__).parents[1] / "config").glob("*.yaml")):
        # the training configs have their own schema
        (config.load_train if path.name.startswith("train") else config.load)(path)


def test_committed_node_parameter_file_is_generated_from_the_schema():
    """config/vo.yaml is a rendering of the defaults, so a parameter is never defined twice."""
    from pathlib import Path
    committed = (Path(__file__).parents[1] / "config" / "vo.yaml").read_text()
    assert committed == config.render_yaml(config.Config(), ros=True), (
        "config/vo.yaml is stale: run `epigraph-vo config --ros > config/vo.yaml`")


def test_command_line_overrides_read_numbers_and_yaml():
    assert config.parse_overrides(["graph.tau=1e-3", "graph.k=8", "matcher.name=loftr",
                                   "ros.base_to_camera=[0, 0, 1, 1, 0, 0, 0]", "x="]) == {
        "graph.tau": 1e-3, "graph.k": 8, "matcher.name": "loftr",
        "ros.base_to_camera": [0, 0, 1, 1, 0, 0, 0], "x": ""}
    with pytest.raises(ConfigError, match="--sim expects KEY=VALUE, got 'oops'"):
        config.parse_overrides(["oops"], "--sim")
    with pytest.raises(ConfigError, match="--set a: not a YAML value"):
        config.parse_overrides(["a=[1, 2"])


ROOTS = {"pipeline": config.Config(), "train": config.TrainConfig(), "suite": config.SuiteConfig()}


def _leaf_fields(cfg, prefix=""):
    import dataclasses
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            yield from _leaf_fields(value, f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}", value, f.metadata


def _violations(value, rules):
    """Values that each break one rule of a leaf (numbers: every bound and NaN)."""
    if isinstance(value, bool):
        return []
    if isinstance(value, list):
        out = []
        length = rules.get("length")
        if isinstance(length, int):
            out.append(list(value) + [value[0] if value else 1.0])
        if (rules.get("items") or {}).get("choices"):
            out.append(["bogus"])
        if value and isinstance(value[0], float):
            out.append([float("nan")] * len(value))
        return out
    out = [] if not rules["choices"] else [
        "bogus" if isinstance(value, str) else max(rules["choices"]) + 1]
    if isinstance(value, (int, float)):
        step = 1 if isinstance(value, int) else 1e-9
        for key, bad in (("ge", -step), ("gt", 0), ("le", step), ("lt", 0)):
            if rules[key] is not None:
                out.append(type(value)(rules[key] + bad) if isinstance(value, float) else rules[key] + bad)
        if isinstance(value, float):
            out += [float("nan"), float("inf")]
    return out


@pytest.mark.parametrize("root", sorted(ROOTS))
def test_every_key_has_a_comment_and_its_default_is_allowed(root):
    cfg = ROOTS[root]
    for path, _, meta in _leaf_fields(cfg):
        assert meta.get("doc"), (f"{root}: {path} has no comment: declare it with "
                                 "param(default, 'comment', ...) in epigraph_vo/config.py")
    rebuilt = config.from_dict(config.flatten(cfg), type(cfg)())  # every default passes the checks
    assert rebuilt == cfg


@pytest.mark.parametrize("root", sorted(ROOTS))
def test_every_rule_of_every_key_is_enforced_with_the_dotted_key(root):
    """Each value out of a key's range, choices or length, and every NaN, is one ConfigError."""
    cfg, checked = ROOTS[root], 0
    for path, value, meta in _leaf_fields(cfg):
        for bad in _violations(value, meta["rules"]):
            with pytest.raises(ConfigError, match=rf"^{re.escape(path)}: expected "):
                config.from_dict({path: bad}, type(cfg)())
            checked += 1
    assert checked > 40


@pytest.mark.parametrize("overrides, message", [
    ({"graph.k": 0}, "graph.k: expected an integer >= 1, got 0"),
    ({"graph.k": -3}, "graph.k: expected an integer >= 1, got -3"),
    ({"solver.torch_threads": -2}, "solver.torch_threads: expected an integer >= 0, got -2"),
    ({"odometry.camera_height_m": float("nan")}, "odometry.camera_height_m: expected a finite number > 0"),
    ({"odometry.scale_policy": "bogus"}, "odometry.scale_policy: expected one of ground_plane, regressed"),
    ({"solver.method": "bogus"}, "solver.method: expected one of ransac, magsac, poselib, network"),
    ({"ros.base_to_camera": [0, 0, 0, 1, 0, 0]}, "ros.base_to_camera: expected a list of 7 values"),
    ({"ros.base_to_camera": [0, 0, 0, 0, 0, 0, 0]}, "ros.base_to_camera: expected x y z qw qx qy qz with a non-zero"),
    ({"ros.base_to_camera": [0, 0, "a", 1, 0, 0, 0]}, "ros.base_to_camera: expected a list whose items"),
    ({"ros.image_topic": ""}, "ros.image_topic: expected a non-empty name"),
    ({"matcher.device": "gpu"}, "matcher.device: expected auto, cpu, cuda or cuda:N"),
    ({"odometry.min_matches": 10, "odometry.min_inliers": 20}, "odometry.min_inliers: expected at most"),
    ({"ba.window": 3, "ba.anchor_keyframes": 3}, "ba.anchor_keyframes: expected fewer than ba.window"),
])
def test_the_reported_bad_values_are_refused_when_the_config_is_built(overrides, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        config.load(None, overrides)


def test_training_values_are_checked_with_the_sections_they_depend_on():
    with pytest.raises(ConfigError, match=r"^lr: expected a finite number >= 0, got nan"):
        config.load_train(None, config.parse_overrides(["lr=nan"]))
    with pytest.raises(ConfigError, match=r"^network.gat_heads: expected a divisor of network.hidden"):
        config.load_train(None, {"network.hidden": 30})
    with pytest.raises(ConfigError, match=r"^graph.extra_features: expected false with graph.node_features: residuals"):
        config.load_train(None, {"graph.extra_features": True})
    coordinates = {"graph.node_features": "coordinates", "network.inputs": "coordinates"}
    with pytest.raises(ConfigError, match=r"^network.in_features: expected 9 with graph.extra_features"):
        config.load_train(None, {**coordinates, "graph.extra_features": True})
    assert config.load_train(None, {**coordinates, "graph.extra_features": True, "network.in_features": 9})
    with pytest.raises(ConfigError, match=r"^data.pairs: expected at least 1 when data.cache is empty"):
        config.load_train(None, {"data.pairs": 0})
    with pytest.raises(ConfigError, match=r"^data.sim.outlier_min: expected at most outlier_max"):
        config.load_train(None, {"data.sim.outlier_min": 0.5, "data.sim.outlier_max": 0.2})
    with pytest.raises(ConfigError, match=r"^data.sim.depth_m: expected a range"):
        config.load_train(None, {"data.sim.depth_m": [80, 3]})


@pytest.mark.parametrize("content, message", [
    (b"\x89PNG\r\n\x1a\n\x00\xff\xfe", "not a text file"),
    (b"- 1\n- 2\n", "expected a mapping of config keys, got a list"),
    (b"42\n", "expected a mapping of config keys, got a int"),
    (b"/**:\n  ros__parameters:\n", None),  # empty parameters: the defaults
    (b"/**:\n  ros__parameters: [1]\n", "ros__parameters: expected a mapping"),
    (b"graph: 3\n", "graph: expected a mapping of keys, got 3"),
    (b"graph.k.x: 3\n", "graph.k: expected an integer, got {'x': 3}"),
])
def test_config_files_of_the_wrong_shape_are_one_line_errors(tmp_path, content, message):
    path = tmp_path / "c.yaml"
    path.write_bytes(content)
    if message is None:
        assert config.load(path) == config.Config()
        return
    with pytest.raises(ConfigError, match=re.escape(message)) as info:
        config.load(path)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)
    with pytest.raises(ConfigError, match="is a folder"):
        config.load(tmp_path)


def test_the_cli_and_replay_refuse_a_bad_value_before_any_work(tmp_path, capsys):
    from epigraph_vo.cli import main
    bag = tmp_path / "no_such_bag"
    assert main(["replay", str(bag), "--out", str(tmp_path / "o"), "--set", "graph.k=0"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "epigraph-vo replay: error: graph.k: expected an integer >= 1, got 0"
    assert main(["train", "--out", str(tmp_path / "t"), "--set", "lr=nan"]) == 2
    assert "lr: expected a finite number >= 0, got nan" in capsys.readouterr().err
    assert not (tmp_path / "o").exists() and not (tmp_path / "t").exists()
