"""ament_python packaging: installs the ament index marker, package.xml and config for ROS 2."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "epigraph_vo"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={PACKAGE: ["models/*.pt", "models/regressors/*.pt", "models/*.md", "data/assets/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools", "numpy", "pyyaml"],
    zip_safe=True,
    maintainer="epigraph_vo maintainers",
    maintainer_email="maintainers@epigraph-vo.invalid",
    description="Monocular visual odometry from relational epipolar graphs (ROS 2 Jazzy).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "vo_node = epigraph_vo.ros.vo_node:main",
            "vo_lifecycle_node = epigraph_vo.ros.lifecycle_node:main",
            "epigraph-vo = epigraph_vo.cli:main",
        ],
    },
)
