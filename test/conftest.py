"""Test isolation for every test that touches ROS 2.

At import (before any test can initialise rclpy) the run gets its own ``ROS_DOMAIN_ID``
and localhost-only discovery, so parallel runs on one machine never see each other's
nodes. The ``processes`` fixture starts child processes and kills every one of them at
teardown, also when the test fails.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ptos_servo.processes import ProcessGroup, isolated_environment

REPO_ROOT = Path(__file__).resolve().parent.parent
SHARED = REPO_ROOT.parent / "shared"

# before any test can initialise rclpy: this run's own domain, localhost discovery only;
# every child inherits it
_isolated = isolated_environment()
os.environ.clear()
os.environ.update(_isolated)

from loop_harness import loop, module_loop  # noqa: E402,F401 (the in-process DDS tests' fixtures)


@pytest.fixture
def processes(tmp_path: Path):
    """A :class:`ProcessGroup` whose children all end with the test; logs in tmp_path."""
    group = ProcessGroup(log_dir=tmp_path / "logs")
    try:
        yield group
    finally:
        group.stop_all(timeout=3.0)


@pytest.fixture
def ros_context():
    """An initialised rclpy context for an in-process node, shut down afterwards."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        context.try_shutdown()


#: fixtures that start ROS 2 nodes or child processes: a test taking one is marked ``ros``
ROS_FIXTURES = frozenset({"processes", "loop", "module_loop", "ros_context", "probe", "ros_env"})


def pytest_collection_modifyitems(config, items) -> None:
    """Every test that takes a fixture of :data:`ROS_FIXTURES` carries the ``ros`` marker
    (``make test-fast`` runs ``-m "not ros"``), whether or not its module says so."""
    for item in items:
        if ROS_FIXTURES & set(getattr(item, "fixturenames", ())) and item.get_closest_marker("ros") is None:
            item.add_marker(pytest.mark.ros)
