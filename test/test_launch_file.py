"""launch/vo.launch.py: what can be checked without the launch package (it has no PyPI wheel):
the file names the installed executables, the installed parameter file and the node's own topic
names in its remappings. `ros2 launch` itself runs only on a full Jazzy install (skipped here)."""
import ast
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from epigraph_vo.config import RosConfig

LAUNCH_FILE = Path(__file__).resolve().parents[1] / "launch" / "vo.launch.py"


@pytest.fixture(scope="module")
def tree():
    return ast.parse(LAUNCH_FILE.read_text())


def calls(tree, name: str):
    """Calls of ``name`` or ``anything.name``."""
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and name in (getattr(n.func, "id", None), getattr(n.func, "attr", None))]


def keyword(call, name):
    return next(k.value for k in call.keywords if k.arg == name)


def test_it_starts_the_installed_executables_of_this_package(tree):
    scripts = {e.name for e in entry_points(group="console_scripts") if e.value.startswith("epigraph_vo.")}
    nodes = calls(tree, "Node")
    assert {ast.literal_eval(keyword(n, "executable")) for n in nodes} == {"vo_node", "vo_lifecycle_node"} <= scripts
    assert {ast.literal_eval(keyword(n, "name")) for n in nodes} == {"vo_node"}
    assert all(keyword(n, "package").id == "PACKAGE" for n in nodes)
    assert "PACKAGE = \"epigraph_vo\"" in LAUNCH_FILE.read_text()


def test_its_parameters_are_the_installed_vo_yaml_and_use_sim_time(tree):
    (join,) = [c for c in calls(tree, "join") if any(isinstance(a, ast.Constant) and a.value == "vo.yaml"
                                                         for a in c.args)]
    assert [a.value for a in join.args[1:]] == ["config", "vo.yaml"]  # share/epigraph_vo/config/vo.yaml
    arguments = {ast.literal_eval(c.args[0]) for c in calls(tree, "DeclareLaunchArgument")}
    assert {"params_file", "image", "camera_info", "use_sim_time", "lifecycle"} <= arguments
    assert all(isinstance(keyword(n, "parameters"), ast.Name) for n in calls(tree, "Node"))


def test_its_remappings_name_the_nodes_default_topics(tree):
    remapped = [ast.literal_eval(e.elts[0]) for e in ast.walk(tree)
                if isinstance(e, ast.Tuple) and len(e.elts) == 2 and isinstance(e.elts[0], ast.Constant)]
    ros = RosConfig()
    assert set(remapped) == {ros.image_topic, ros.camera_info_topic}


def test_ros2_launch_builds_the_description():
    pytest.importorskip("launch_ros", reason="the launch and launch_ros packages have no PyPI wheel: "
                                             "`ros2 launch epigraph_vo vo.launch.py` needs a full Jazzy install")
    from scripts import load_script

    description = load_script(LAUNCH_FILE).generate_launch_description()
    assert len(description.entities) >= 7
