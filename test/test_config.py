"""The typed config: defaults, ROS parameter files, dotted overrides, and rejection of unknown keys."""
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
    assert a.matcher.name == "loftr" and a.graph.k == 8 and a.graph.tau == 1e-4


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
        if path.name != "train.yaml":  # the training config has its own schema
            config.load(path)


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
