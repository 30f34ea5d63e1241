"""The ROS 2 layout: colcon builds the ament_python package, and ros2 run would find the node."""
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_FILES = ["package.xml", "setup.py", "setup.cfg", "resource", "config", "launch", "epigraph_vo"]


def test_package_xml_declares_ament_python_and_the_ros_dependencies():
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "epigraph_vo"
    assert root.find("export/build_type").text == "ament_python"
    exec_deps = {e.text for e in root.findall("exec_depend")}
    assert {"rclpy", "sensor_msgs", "nav_msgs", "geometry_msgs", "std_msgs", "std_srvs", "diagnostic_msgs",
            "lifecycle_msgs", "tf2_msgs", "launch", "launch_ros"} <= exec_deps
    assert "python3-pytest" in {e.text for e in root.findall("test_depend")}


def test_colcon_builds_the_ros2_layout(tmp_path):
    colcon = Path(sys.executable).with_name("colcon")
    if not colcon.exists():
        pytest.fail("colcon is not installed in the venv: run `make test`, which installs it")
    src = tmp_path / "src" / "epigraph_vo"
    src.mkdir(parents=True)
    for name in PACKAGE_FILES:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        else:
            shutil.copy2(path, src / name)
    env = {k: v for k, v in os.environ.items() if not k.startswith("COLCON")}
    result = subprocess.run(
        [str(colcon), "--log-base", str(tmp_path / "log"), "build", "--base-paths", str(tmp_path / "src"),
         "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install"),
         "--event-handlers", "console_direct-"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    prefix = tmp_path / "install" / "epigraph_vo"
    assert (prefix / "share/ament_index/resource_index/packages/epigraph_vo").is_file()
    assert (prefix / "share/epigraph_vo/package.xml").is_file()
    assert (prefix / "share/epigraph_vo/config/vo.yaml").is_file()
    assert (prefix / "share/epigraph_vo/launch/vo.launch.py").is_file()
    for script in ("vo_node", "vo_lifecycle_node", "epigraph-vo"):
        exe = prefix / "lib/epigraph_vo" / script
        assert exe.is_file() and os.access(exe, os.X_OK), f"missing lib/epigraph_vo/{script}"
    installed = next(prefix.glob("lib/python3*/site-packages/epigraph_vo"), None)
    assert installed is not None, "the package itself was not installed"
    shipped = {p.relative_to(ROOT / "epigraph_vo") for p in (ROOT / "epigraph_vo/models").rglob("*.pt")}
    assert shipped, "no shipped weights found"
    missing = sorted(str(p) for p in shipped if not (installed / p).is_file())
    assert not missing, f"weights not installed (setup.py package_data): {missing}"
