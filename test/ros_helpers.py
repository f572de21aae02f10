"""ROS test isolation for the bag tests (to be merged into the lead's conftest.py).

Each test session gets its own ROS_DOMAIN_ID (1..101 from the pid) and localhost-only
discovery; child processes get the workspace environment with the source tree first on
PYTHONPATH; every child started through :class:`Processes` is killed at teardown.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Iterator

import pytest

from ptos_servo.workspace import (
    GUARD_VARIABLE, install_base, repository_root, workspace_environment)

REPO = repository_root()
PEER_BAGS = REPO.parent / "shared" / "peer-bags"


def isolated_ros_environment() -> dict[str, str]:
    """This process's environment for ROS children: own domain, localhost, workspace paths."""
    env = workspace_environment(install_base(), dict(os.environ))
    env[GUARD_VARIABLE] = str(install_base())
    env["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 101)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture(scope="session")
def ros_env() -> Iterator[dict[str, str]]:
    """Environment for children; also applied to this process (for an in-test rclpy)."""
    env = isolated_ros_environment()
    saved = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    yield env
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


class Processes:
    """Start children (``python -m MODULE ARGS``); all are killed at teardown."""

    def __init__(self, env: dict[str, str]):
        self.env = env
        self.started: list[subprocess.Popen[str]] = []

    def python(self, module: str, *args: str, **kwargs: object) -> subprocess.Popen[str]:
        process = subprocess.Popen([sys.executable, "-m", module, *args], env=self.env,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                   **kwargs)  # type: ignore[call-overload]
        self.started.append(process)
        return process

    def ptos(self, *args: str) -> subprocess.Popen[str]:
        return self.python("ptos_servo.cli.main", *args)

    def kill_all(self) -> None:
        for process in self.started:
            if process.poll() is None:
                process.send_signal(signal.SIGKILL)
            try:
                process.communicate(timeout=10)
            except (subprocess.TimeoutExpired, ValueError):
                pass


@pytest.fixture
def processes(ros_env: dict[str, str]) -> Iterator[Processes]:
    started = Processes(ros_env)
    try:
        yield started
    finally:
        started.kill_all()


def peer_bags() -> Path:
    """``<repo>/../shared/peer-bags``; the calling test is skipped when it is absent."""
    if not PEER_BAGS.is_dir():
        pytest.skip(f"peer bags not found at {PEER_BAGS} (CI puts shared/ beside the clone)")
    return PEER_BAGS
