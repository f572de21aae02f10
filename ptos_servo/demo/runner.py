"""Run one :class:`~ptos_servo.demo.campaigns.Scenario` over ROS and return its bag.

Each run is ``ptos run`` in a child process (a :class:`~ptos_servo.processes.ProcessGroup`,
in a ROS domain reserved for this process, localhost discovery only): simulator,
controller, set-point driver and recorder as separate nodes (lockstep by default, so runs
are deterministic). The
scenario's parameter overrides go into one ROS 2 parameter file beside the bag
(``<out>/config/<name>.yaml``, sections ``controller`` and ``simulator``), built from the
paper's files in ``config/``. No rclpy in this process.
"""

from __future__ import annotations

import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ptos_servo.demo.campaigns import Scenario
from ptos_servo.errors import RunError
from ptos_servo.paramfile import PARAMETERS_KEY, section_key
from ptos_servo.processes import ProcessGroup, isolated_environment, ptos_argv
from ptos_servo.workspace import DEFAULT_CONFIGS, config_dir
#: Simulator settings of every demo run: motor state at every sample, for the dq figures.
RECORDING = {"motor_state_rate": 500.0}


@dataclass(frozen=True)
class RunResult:
    """Where a run's outputs are and how long it took (wall clock) [s]."""

    scenario: Scenario
    bag: Path
    log_dir: Path
    wall_time: float


def _set_dotted(section: dict[str, Any], name: str, value: Any) -> None:
    """Set ``a.b`` as ``section['a']['b']`` (the nesting ROS parameter files use)."""
    *parents, leaf = name.split(".")
    for parent in parents:
        section = section.setdefault(parent, {})
    section[leaf] = value


def scenario_parameters(scenario: Scenario, base_dir: Path | None = None) -> dict[str, Any]:
    """The ROS parameter-file content for ``scenario``: base values plus its overrides."""
    document: dict[str, Any] = {}
    for name in DEFAULT_CONFIGS:
        with open((base_dir or config_dir()) / name, encoding="utf-8") as stream:
            document.update(yaml.safe_load(stream))
    for node, overrides in (("controller", scenario.controller),
                            ("simulator", {**RECORDING, **scenario.simulator})):
        params = document.setdefault(section_key(node), {}).setdefault(PARAMETERS_KEY, {})
        for name, value in overrides.items():
            _set_dotted(params, name, float(value))
    return document


def write_parameters(scenario: Scenario, path: Path) -> Path:
    """Write the scenario's parameter file to ``path``; return it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(scenario_parameters(scenario), sort_keys=False), encoding="utf-8")
    return path


def run_command(scenario: Scenario, params_file: Path, bag: Path, log_dir: Path,
                mode: str = "lockstep") -> list[str]:
    """The ``ptos run`` argv of a scenario."""
    sequence = " ".join(f"{r:.12g}" for r in scenario.setpoint_sequence)
    holds = f"--sequence {sequence} --hold {scenario.hold:g}"
    return ptos_argv("run", "--mode", mode, "--plant", scenario.plant, "--config", str(params_file),
                     "--setpoints", holds, "--record", str(bag), "--log-dir", str(log_dir))


def run_scenario(scenario: Scenario, out_dir: Path, *, mode: str = "lockstep",
                 timeout: float | None = None) -> RunResult:
    """Run ``scenario`` into ``out_dir/bags/<name>``; raise :class:`RunError` on failure.

    ``timeout`` [s of wall time] defaults to 60 s plus 20 × the simulated duration.
    """
    bag = out_dir / "bags" / scenario.name
    log_dir = out_dir / "logs" / scenario.name
    params_file = write_parameters(scenario, out_dir / "config" / f"{scenario.name}.yaml")
    if bag.exists():
        raise RunError(f"{bag} exists already: choose another output folder")
    argv = run_command(scenario, params_file, bag, log_dir, mode)
    limit = timeout if timeout is not None else 60.0 + 20.0 * scenario.duration
    started = time.monotonic()
    # a ROS domain of this process's own, localhost only: no other ROS traffic on the machine
    # (another run, another user's set-points) can reach the run's nodes; on a timeout or an
    # error, leaving the group stops ptos run, and ptos run its nodes
    with ProcessGroup(env=isolated_environment()) as group:
        child = group.start(scenario.name, argv, capture=True)
        try:
            stdout, stderr = child.popen.communicate(timeout=limit)
        except subprocess.TimeoutExpired as exc:
            raise RunError(f"{scenario.name}: no result after {limit:.0f} s (logs: {log_dir})") from exc
    wall = time.monotonic() - started
    if child.popen.returncode != 0:
        detail = (stderr or stdout).strip().splitlines()[-1:] or [""]
        raise RunError(f"{scenario.name}: ptos run exited with {child.popen.returncode}: {detail[0]} "
                       f"(logs: {log_dir})")
    if not any(bag.glob("*.mcap")):
        raise RunError(f"{scenario.name}: no bag was written (logs: {log_dir})")
    return RunResult(scenario, bag, log_dir, wall)
