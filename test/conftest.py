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

from ptos_servo.processes import ProcessGroup

REPO_ROOT = Path(__file__).resolve().parent.parent
SHARED = REPO_ROOT.parent / "shared"

# 1..100, from the pid: two runs at once on one machine get different domains.
os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 100)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_STATIC_PEERS"] = ""
os.environ.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it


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
