"""Where the bag library finds message definitions: as ROS does, not in the checkout.

A package's ``share/<pkg>/msg/*.msg`` is taken from the prefix that registers it in the ament
index on ``AMENT_PREFIX_PATH``; without one, from the prefix of the importable generated Python
package; then from ``sys.prefix`` (the ROS wheels). Fake packages in temporary prefixes.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Iterator

import pytest

from ptos_servo.bag import schema
from ptos_servo.bag.errors import UnknownTypeError

PYTHON_DIR = f"python{sys.version_info.major}.{sys.version_info.minor}"


@pytest.fixture(autouse=True)
def fresh_caches() -> Iterator[None]:
    caches = (schema._interface_file, schema.full_definition, schema.type_hash)
    for cache in caches:
        cache.cache_clear()
    yield
    for cache in caches:
        cache.cache_clear()


def make_prefix(root: Path, package: str, text: str, *, indexed: bool,
                python: bool = False) -> Path:
    """A prefix with ``share/<package>/msg/Thing.msg``, optionally in the ament index and with
    a generated Python package ``lib/pythonX.Y/site-packages/<package>``."""
    (root / "share" / package / "msg").mkdir(parents=True)
    (root / "share" / package / "msg" / "Thing.msg").write_text(text)
    if indexed:
        index = root / schema.INTERFACE_INDEX
        index.mkdir(parents=True)
        (index / package).write_text("msg/Thing.idl\nmsg/Thing.msg\n")
    if python:
        generated = root / "lib" / PYTHON_DIR / "site-packages" / package
        generated.mkdir(parents=True)
        (generated / "__init__.py").write_text("")
    return root


def test_the_ament_index_decides_between_prefixes(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    stray = make_prefix(tmp_path / "stray", "fake_msgs", "int32 stray\n", indexed=False)
    real = make_prefix(tmp_path / "real", "fake_msgs", "int32 real\n", indexed=True)
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{stray}:{real}")
    assert schema.msg_text("fake_msgs/msg/Thing") == "int32 real\n"
    assert schema.package_prefixes("fake_msgs")[0] == real


def test_unindexed_generated_package_is_found_by_its_location(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    prefix = make_prefix(tmp_path / "p", "fake_gen_msgs", "float64 x\n", indexed=False,
                         python=True)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    monkeypatch.syspath_prepend(str(prefix / "lib" / PYTHON_DIR / "site-packages"))
    assert schema.msg_text("fake_gen_msgs/msg/Thing") == "float64 x\n"
    assert "fake_gen_msgs" not in sys.modules  # located, not imported


def test_definition_missing_everywhere_names_the_places(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    with pytest.raises(UnknownTypeError, match=r"share/none_msgs/msg/Thing\.msg.*ament index"):
        schema.full_definition("none_msgs/msg/Thing")


def test_installed_packages_without_the_checkouts_install_dir(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """ptos_msgs through its prefix in the index (as a sourced workspace sets it), std_msgs and
    sensor_msgs from the ROS wheels in sys.prefix; the checkout's install/ is not searched."""
    import ptos_msgs

    prefix = Path(ptos_msgs.__file__).resolve().parents[4]
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    text = schema.full_definition("ptos_msgs/msg/ControllerState")
    assert "MSG: std_msgs/Header" in text and "MSG: builtin_interfaces/Time" in text
    assert schema.type_hash("ptos_msgs/msg/ControllerState").startswith("RIHS01_")
    assert "MSG: geometry_msgs/Vector3" in schema.full_definition("sensor_msgs/msg/Imu")
    assert schema.msg_text("std_msgs/msg/Float64").strip().endswith("float64 data")


def test_bag_library_does_not_import_the_workspace_module() -> None:
    code = ("import sys, pkgutil, importlib, ptos_servo.bag as b\n"
            "for m in pkgutil.iter_modules(b.__path__):\n"
            "    importlib.import_module('ptos_servo.bag.' + m.name)\n"
            "print(sorted(n for n in sys.modules if n in ('ptos_servo.workspace', 'rclpy')))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"
