"""Every module outside ``ptos_servo.nodes`` imports without loading rclpy (the layering).

The modules are found by walking the packages with :mod:`pkgutil` (a new module is checked
without being listed here) and imported one by one in a fresh interpreter, so that what this
test process has loaded already cannot hide an import.
"""

from __future__ import annotations

import json
import pkgutil
import subprocess
import sys

import ptos_servo
import ptos_sim

#: Packages whose every module must import without rclpy (the CLI loads it in its handlers).
PURE_PACKAGES = ("ptos_servo.core", "ptos_servo.closedloop", "ptos_servo.drive", "ptos_servo.bag",
                 "ptos_servo.analysis", "ptos_servo.tuning", "ptos_servo.demo", "ptos_servo.cli",
                 "ptos_servo.canopen", "ptos_sim")
#: The only package that may load rclpy at import.
ROS_PACKAGES = ("ptos_servo.nodes",)


def pure_modules() -> list[str]:
    """Every module of the pure packages and every top-level module of ptos_servo."""
    names = [m.name for m in pkgutil.iter_modules(ptos_servo.__path__, "ptos_servo.") if not m.ispkg]
    packages = {m.name for m in pkgutil.iter_modules(ptos_servo.__path__, "ptos_servo.") if m.ispkg}
    packages.add("ptos_sim")
    assert packages == set(PURE_PACKAGES) | set(ROS_PACKAGES), "a new package: classify it here"
    for package in PURE_PACKAGES:
        module = __import__(package, fromlist=["__path__"])
        names.append(package)
        names += [m.name for m in pkgutil.walk_packages(module.__path__, package + ".")]
    return sorted(names)


def test_the_walk_finds_the_layers() -> None:
    names = pure_modules()
    for expected in ("ptos_servo.errors", "ptos_servo.supervision", "ptos_servo.setpoints",
                     "ptos_servo.validation", "ptos_servo.processes", "ptos_servo.workspace",
                     "ptos_servo.core.controller", "ptos_servo.closedloop.experiments",
                     "ptos_servo.bag.reader", "ptos_servo.analysis.moves", "ptos_sim.stepping",
                     "ptos_sim.pmsm", "ptos_servo.cli.offline", "ptos_servo.canopen.master",
                     "ptos_sim.canopen.drive"):
        assert expected in names
    assert not [n for n in names if n.startswith("ptos_servo.nodes")]
    assert ptos_sim.__name__ == "ptos_sim"


def test_every_pure_module_imports_without_rclpy() -> None:
    code = (
        "import importlib, json, sys\n"
        "loaded = []\n"
        f"for name in {pure_modules()!r}:\n"
        "    importlib.import_module(name)\n"
        "    if 'rclpy' in sys.modules:\n"
        "        loaded.append(name)\n"
        "        break\n"
        "import ptos_servo.core.params as p\n"
        "assert p.PtosParams().k1 > 0\n"
        "print(json.dumps(loaded))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.splitlines()[-1]) == [], "this module loaded rclpy"
