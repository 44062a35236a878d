"""The `firefight` ROS 2 package (ament_python) for `colcon build`: the repository's Python packages,
installed with the node entry points of setup.cfg, e.g.

    colcon build --base-paths ros2_ws/src && source install/setup.bash
    ros2 run firefight uav_node --ros-args -p uav_id:=3

The Python dependencies the nodes import beyond ROS (numba, msgspec, torch for policy folders, ...)
are those of the repository's pyproject.toml: `pip install -e '.[torch]'` in the same environment.
"""

import os
from pathlib import Path

from setuptools import setup

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]  # the repository
PACKAGES = ["sim_node", "firefight_msgs_json", "command_center_node", "base_node", "uav_node", "firefight_ros",
            "firefight", "firefight.levels", "firefight.runtime", "firefight.baselines", "firefight.evaluation",
            "firefight.training"]


def rel(path: Path) -> str:
    """Paths relative to this folder (colcon refuses absolute data_files)."""
    return os.path.relpath(path, HERE)


DIRS = {p: rel(ROOT / p.replace(".", "/")) for p in PACKAGES}
DIRS["firefight_ros"] = rel(ROOT / "ros2_ws" / "firefight_ros")
DIRS["firefight.training"] = rel(ROOT / "training")

setup(
    name="firefight",
    version="0.1.0",
    packages=PACKAGES,
    package_dir=DIRS,
    package_data={"sim_node": ["scenarios/*.yaml"], "firefight.levels": ["levels.yaml"],
                  "firefight.baselines": ["planners.yaml"], "firefight.training": ["configs/*.yaml"],
                  "firefight_msgs_json": ["schema/*.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/firefight"]),
        ("share/firefight", ["package.xml", rel(ROOT / "ros2_ws" / "params.yaml")]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="firefight developers",
    maintainer_email="firefight@example.org",
    description="Cooperative wildfire suppression with amphibious firefighting UAVs: the ROS 2 node graph",
    license="MIT",
)
