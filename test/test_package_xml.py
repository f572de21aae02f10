"""package.xml declares what the package imports (rosdep keys), without a ROS install."""

from __future__ import annotations

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

#: requirements.txt name -> its rosdep key (rosdistro rosdep/python.yaml); mcap comes with
#: mcap-ros2-support (the pip package requires it; mcap has no key of its own)
ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "PyYAML": "python3-yaml",
               "matplotlib": "python3-matplotlib", "numba": "python3-numba",
               "mcap-ros2-support": "mcap-ros2-support"}


def _depends(kind: str) -> set[str]:
    root = ET.parse(REPO / "package.xml").getroot()
    return {e.text or "" for e in root.iter(kind)}


def _imported_ros_packages() -> set[str]:
    names: set[str] = set()
    for path in (REPO / "ptos_servo").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            modules = ([a.name for a in node.names] if isinstance(node, ast.Import)
                       else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for module in modules:
                top = module.split(".")[0]
                if top.endswith(("_msgs", "_srvs", "_interfaces")) or top == "rclpy":
                    names.add(top)
    return names


def test_every_imported_ros_package_is_an_exec_depend() -> None:
    imported = _imported_ros_packages()
    assert {"rclpy", "diagnostic_msgs", "sensor_msgs", "ptos_msgs"} <= imported
    assert imported <= _depends("exec_depend")


def test_the_python_libraries_have_their_rosdep_keys() -> None:
    pinned = {line.split("==")[0] for line in (REPO / "requirements.txt").read_text().splitlines()
              if "==" in line and not line.startswith("#")}
    assert set(ROSDEP_KEYS) <= pinned
    assert set(ROSDEP_KEYS.values()) <= _depends("exec_depend")
