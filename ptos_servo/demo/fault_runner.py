"""Run the fault-injection campaign (:mod:`ptos_servo.demo.faults`) over ROS and report it.

Each case: recorder, controller, injector (:mod:`ptos_servo.nodes.fault_injector`) and
simulator (double integrator) as separate processes in a ROS domain of this process's own,
each case's parameter file beside its bag; the case ends when the injector exits (at the
end of its ``duration`` after the injection), bounded by a wall-time limit. Writes
``<out>/bags/<case>``, ``<out>/logs/<case>/``, ``<out>/report.md`` and
``<out>/summary.json``. No rclpy in this process.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

from ptos_servo.demo.campaigns import Scenario
from ptos_servo.demo.faults import FaultCase, Measured, cases, measure, table, verdict
from ptos_servo.demo.runner import write_parameters
from ptos_servo.errors import PtosError, RunError
from ptos_servo.processes import ProcessGroup, isolated_environment, ptos_argv

#: Topics each case records (the relayed encoder too; the injection marker).
TOPICS = ("setpoint", "encoder", "encoder_in", "iq_command", "controller_state", "motor_state",
          "fault_injection")
#: Lockstep: wall time the simulator waits for an answer before stepping with 0 A [s]
#: (a dropped or re-stamped sample, a stopped controller, costs this much).
LOCKSTEP_TIMEOUT = 0.05

Row = tuple[FaultCase, "Measured | None", bool, str]


def case_commands(case: FaultCase, params: Path, bag: Path) -> dict[str, list[str]]:
    """argv of recorder, controller, simulator (in start order; the injector needs the pid)."""
    lockstep = case.mode == "lockstep"
    files = ["--config", str(params)]
    controller = ptos_argv("controller", *files, "--ros-args", "-p",
                           f"use_sim_time:={'true' if lockstep else 'false'}",
                           *(["-r", "encoder:=encoder_in"] if case.relayed else []))
    # encoder subscribers before t = 0: recorder, injector, and the controller unless relayed
    simulator = ptos_argv("simulator", *files, "--ros-args", "-p", f"mode:={case.mode}",
                          "-p", "plant:=double_integrator",
                          "-p", f"lockstep_subscribers:={2 + (not case.relayed)}",
                          "-p", "lockstep_recorders:=1",
                          "-p", f"lockstep_timeout:={LOCKSTEP_TIMEOUT!r}")
    return {"recorder": ptos_argv("record", str(bag), "--topics", *TOPICS),
            "controller": controller, "simulator": simulator}


def injector_argv(case: FaultCase, controller_pid: int) -> list[str]:
    """argv of the case's injector node."""
    params = [f"{k}:={v!r}" if not isinstance(v, str) else f"{k}:={v}" for k, v in case.injector.items()]
    params.append(f"controller_pid:={controller_pid}")
    return [sys.executable, "-m", "ptos_servo.nodes.fault_injector", "--ros-args",
            *(w for p in params for w in ("-p", p))]


def run_case(case: FaultCase, out: Path, timeout: float = 120.0) -> Path:
    """Run one case into ``out/bags/<name>``; return the bag. RunError on failure."""
    bag, log_dir = out / "bags" / case.name, out / "logs" / case.name
    if bag.exists():
        raise RunError(f"{bag} exists already: choose another output folder")
    scenario = Scenario(case.name, case.name, "double_integrator", (), case.window,
                        controller=case.controller, simulator=case.simulator)
    params = write_parameters(scenario, out / "config" / f"{case.name}.yaml")
    argv = case_commands(case, params, bag)
    with ProcessGroup(log_dir=log_dir, env=isolated_environment()) as group:
        recorder = group.start("recorder", argv["recorder"])
        controller = group.start("controller", argv["controller"])
        injector = group.start("injector", injector_argv(case, controller.popen.pid))
        simulator = group.start("simulator", argv["simulator"])
        try:
            status = injector.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired as exc:
            raise RunError(f"{case.name}: the injector did not finish in {timeout:.0f} s (logs: {log_dir})") from exc
        if status != 0:
            raise RunError(f"{case.name}: the injector exited with {status} (logs: {log_dir})")
        for child in (simulator, controller, recorder):  # the recorder last: it flushes
            group.stop(child, timeout=10.0)
    if not any(bag.glob("*.mcap")):
        raise RunError(f"{case.name}: no bag was written (logs: {log_dir})")
    return bag


def run_campaign(out: Path, selected: tuple[FaultCase, ...] | None = None,
                 progress: Callable[[str], None] = lambda _: None) -> list[Row]:
    """Run the cases (default: all of :func:`cases`) into ``out``; write the report and the
    summary; return (case, measured, passed, why) per case."""
    rows: list[Row] = []
    for case in selected or cases():
        started = time.monotonic()
        try:
            measured: Measured | None = measure(run_case(case, out), case.window)
            passed, why = verdict(case, measured)  # type: ignore[arg-type]
        except PtosError as exc:
            measured, passed, why = None, False, str(exc)
        rows.append((case, measured, passed, why))
        progress(f"{case.name:<18} {'PASS' if passed else 'FAIL'}  {why}  [{time.monotonic() - started:.1f} s]")
    write_report(out, rows)
    return rows


def write_report(out: Path, rows: list[Row]) -> Path:
    """``<out>/report.md`` (the table) and ``<out>/summary.json``."""
    out.mkdir(parents=True, exist_ok=True)
    lines = ["# Fault injection", "",
             "Double integrator (b = 1120, u_max = 1.5 A, current_limit = 2.7 A). Times from the "
             "injection (the injector's marker on `fault_injection`, the stamp of the sample it "
             "acted on) to the first FAULT/QUICK_STOP `controller_state` and to the first "
             "`motor_state` from which i_q = 0 A for good; peaks from `motor_state` after the "
             "injection.", "", *table(rows), ""]
    (out / "report.md").write_text("\n".join(lines), encoding="utf-8")
    summary = [{"case": c.name, "mode": c.mode, "expected": c.expected, "passed": p, "detail": why,
                "fault_time": None if m is None else m.fault_time,
                "zero_time": None if m is None else m.zero_time,
                "fault_bits": None if m is None else m.fault_bits,
                "peak_speed": None if m is None else m.peak_speed,
                "peak_current": None if m is None else m.peak_current} for c, m, p, why in rows]
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return out / "report.md"
