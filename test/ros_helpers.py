"""Helpers of the bag tests and benchmark: isolated ROS children with captured output.

Isolation and process management are :mod:`ptos_servo.processes`' (the same as
``conftest.py``'s); this module only adapts them to the bag tests' use: children started
as ``python -m MODULE ARGS`` whose output the test reads with ``communicate()``.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator

import pytest

from ptos_servo.processes import ProcessGroup, isolated_ros_environment
from ptos_servo.workspace import repository_root

REPO = repository_root()
PEER_BAGS = REPO.parent / "shared" / "peer-bags"


@pytest.fixture(scope="session")
def ros_env() -> dict[str, str]:
    """The children's environment: this (already isolated) process's, unbuffered."""
    return isolated_ros_environment()


class Processes:
    """Children started as ``python -m MODULE ARGS`` with captured output; all stopped by
    :meth:`kill_all` (a :class:`ProcessGroup`: SIGINT, SIGTERM, SIGKILL to each group)."""

    def __init__(self, env: dict[str, str]):
        self.group = ProcessGroup(env=env)

    def python(self, module: str, *args: str) -> subprocess.Popen[str]:
        return self.group.start(module, [sys.executable, "-m", module, *args], capture=True).popen

    def ptos(self, *args: str) -> subprocess.Popen[str]:
        return self.python("ptos_servo.cli.main", *args)

    def kill_all(self) -> None:
        self.group.stop_all(timeout=3.0)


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


def wait_for_line(child, matches, timeout: float, what: str) -> None:
    """Bounded wait [s] until a line of ``child``'s log (a started ProcessGroup child) makes
    ``matches(line)`` true: the process's own word that something happened (fails the test
    with ``what`` when the child ends or the time is up)."""
    assert child.log_path is not None
    deadline = time.monotonic() + timeout
    while not any(matches(line) for line in child.log_path.read_text(errors="replace").splitlines()):
        if not child.running or time.monotonic() > deadline:
            pytest.fail(f"{child.name} did not log {what} within {timeout} s")
        time.sleep(0.02)
