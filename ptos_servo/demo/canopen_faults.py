"""The fault campaign over CANopen (``ptos demo --only canopen``; pure, no ROS).

Each case runs the CANopen master (:class:`~ptos_servo.canopen.master.CanopenMaster`) and
one emulated CiA 402 drive (:mod:`ptos_sim.canopen`) on a python-can virtual bus of its own,
in real time (the master's SYNC every T, the drive's own clock, the master's watch every
:data:`WATCH` s, as the master node runs them): the drive is enabled, driven at
:data:`DRIVE_CURRENT` for :data:`DRIVE_TIME` so the rotor turns, then the case's fault is
injected. Measured from the injection: the time until the master latched the fault (its
reason must name the drive and the code), until the drive's power stage commanded no more
torque (0 A or at rest after its quick stop), the peak |i_q| and |omega| of the motor, and
whether the rotor ended at rest where the case wants it braked. A run in which the master
latched a fault before the injection (a loaded host's stall beyond the heartbeat or SYNC
bound) measured nothing: the case runs again, at most :data:`ATTEMPTS` times. The master killed is the
master's SYNC and heartbeat stopping in this process (the drive's own heartbeat consumer
must quick-stop it); ``ptos canopen-drive`` with a master process SIGKILLed is the same over
a bus between processes.
"""

from __future__ import annotations

import json
import threading
import time
import uuid
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

from ptos_servo.canopen import profile as p
from ptos_servo.canopen.master import CanopenMaster
from ptos_servo.canopen.settings import MasterSettings, drive_specs
from ptos_sim.canopen import EDS_PATH
from ptos_sim.canopen.bus import EmulatedBus
from ptos_sim.canopen.drive import AT_REST, REST_SPEED

#: the master's own checks [s] (the node's timer)
WATCH = 0.01
#: the current that turns the rotor before the injection [A], and for how long [s]
DRIVE_CURRENT = 0.5
DRIVE_TIME = 0.1
#: how long each case runs after the injection [s]
AFTER = 1.0
#: a fault must latch, and the torque go, within this of the injection [s]
REACTION_BOUND = 0.5
#: runs of a case at most: a run whose master latched a fault before the injection (a loaded
#: host stalled its threads beyond the heartbeat or SYNC bound: the product's own reaction,
#: the case's measurement void) is run again on a fresh bus
ATTEMPTS = 3



@dataclass(frozen=True)
class Case:
    """One fault: what is injected, the text the master's reason must hold, whether the
    rotor must end braked to rest."""

    name: str
    what: str
    expect: str
    braked: bool


CASES = (
    Case("fault_bit", "the drive sets its statusword's fault bit (no EMCY)", "fault bit set", False),
    Case("emcy", "the drive reports an over-current (EMCY 0x2310, fault)",
         "EMCY 0x2310 (continuous over-current)", False),
    Case("sto", "safe torque off input (EMCY 0x9000, fault)", "EMCY 0x9000", False),
    Case("heartbeat_lost", "the drive's heartbeat stops (the drive runs on)", "heartbeat lost", True),
    Case("master_killed", "the master's SYNC and heartbeat stop (the drive's consumer must act)",
         "", True),
    Case("sync_stall", "the master's SYNC stops (its heartbeat goes on)", "SYNC stalled", True),
)


@dataclass
class Result:
    """What a case showed (times [s] from the injection; None: never)."""

    case: Case
    fault_time: float | None
    off_time: float | None
    peak_current: float
    peak_speed: float
    end_speed: float
    reason: str
    state: str
    passed: bool
    why: str
    disturbed: bool = False  # a fault latched before the injection: no measurement
    attempts: int = 1


def _inject(case: Case, master: CanopenMaster, bus: EmulatedBus) -> None:
    drive = bus.drives[0]
    if case.name == "fault_bit":
        drive.inject("encoder", emcy=False)
    elif case.name == "emcy":
        drive.inject("over_current")
    elif case.name == "sto":
        drive.inject("sto")
    elif case.name == "heartbeat_lost":
        drive.node.nmt.stop_heartbeat()
    elif case.name == "master_killed":
        master.sync.stop()
        master.stop_heartbeat()
    elif case.name == "sync_stall":
        master.sync.stop()


def run_case(case: Case, settings: MasterSettings | None = None) -> Result:
    """One case on a bus of its own (module docstring)."""
    channel = f"demo-{uuid.uuid4().hex}"
    s = settings or MasterSettings(can_interface="virtual", can_channel=channel, emulate=True)
    lines: list[str] = []
    master = CanopenMaster(s, drive_specs([1], ["rotor"]), EDS_PATH, report=lines.append)
    bus = EmulatedBus(s.can_interface, s.can_channel, [1])
    stop = threading.Event()
    watching = [True]  # the master's watch; the master killed watches no more

    def watch() -> None:
        while not stop.wait(WATCH):
            if watching[0]:
                master.watch()

    driving = [True]

    def on_cycle(cycle) -> None:
        if driving[0]:
            master.command({"rotor": DRIVE_CURRENT}, cycle.stamp_ns)

    master.on_cycle = on_cycle
    thread = threading.Thread(target=watch, daemon=True)
    try:
        master.connect()
        bus.start(master.network)
        master.start()
        thread.start()
        why = master.enable()
        if why is not None:
            return Result(case, None, None, 0.0, 0.0, 0.0, "", "", False, f"not enabled: {why}",
                          disturbed=bool(master.faults.describe()))
        time.sleep(DRIVE_TIME)
        if master.faults.describe():
            return Result(case, None, None, 0.0, 0.0, 0.0, "", "", False,
                          f"fault latched before the injection: {master.faults.describe()}",
                          disturbed=True)
        driving[0] = False
        drive = bus.drives[0]
        t0 = time.monotonic()
        if case.name == "master_killed":
            watching[0] = False
        _inject(case, master, bus)
        fault_time = off_time = None
        peak_i = peak_w = 0.0
        while time.monotonic() - t0 < AFTER:
            now = time.monotonic() - t0
            with drive.lock:
                state = drive.plant.state()
                on = drive.device.torque_on and not (drive.device.state == p.QUICK_STOP_ACTIVE
                                                     and abs(drive.plant.speed) < REST_SPEED)
            peak_i, peak_w = max(peak_i, abs(state["iq"])), max(peak_w, abs(state["speed"]))
            if fault_time is None and master.faults.describe():
                fault_time = now
            if off_time is None and (not on or drive.device.state == p.QUICK_STOP_ACTIVE):
                off_time = now
            time.sleep(0.001)
        reason = master.faults.describe()
        end_speed = abs(drive.plant.speed)
        return _judge(case, fault_time, off_time, peak_i, peak_w, end_speed, reason,
                      drive.device.state)
    finally:
        stop.set()
        bus.stop()
        if master.network.bus is not None:
            master.stop()


def _judge(case: Case, fault_time, off_time, peak_i, peak_w, end_speed, reason, state) -> Result:
    problems = []
    if case.expect:
        if fault_time is None or fault_time > REACTION_BOUND:
            problems.append(f"no fault latched within {REACTION_BOUND} s")
        elif case.expect not in reason or "drive 1 (rotor)" not in reason and "SYNC" not in reason:
            problems.append(f"the reason {reason!r} does not name {case.expect!r}")
    if off_time is None or off_time > REACTION_BOUND:
        problems.append(f"torque not off within {REACTION_BOUND} s")
    if case.braked and (end_speed >= AT_REST or state != p.SWITCH_ON_DISABLED):
        problems.append(f"not braked to rest: {end_speed:.3f} rad/s, {state}")
    return Result(case, fault_time, off_time, peak_i, peak_w, end_speed, reason, state,
                  not problems, "; ".join(problems))


def _ms(value: float | None) -> str:
    return "-" if value is None else f"{value * 1e3:.1f}"


def table(results: list[Result]) -> str:
    """The campaign's Markdown table."""
    rows = ["| case | injected | fault latched [ms] | torque off [ms] | peak i_q [A] | "
            "peak speed [rad/s] | end speed [rad/s] | verdict |",
            "|---|---|---|---|---|---|---|---|"]
    for r in results:
        verdict = "PASS" if r.passed else f"FAIL: {r.why}"
        rows.append(f"| {r.case.name} | {r.case.what} | {_ms(r.fault_time)} | {_ms(r.off_time)} | "
                    f"{r.peak_current:.2f} | {r.peak_speed:.1f} | {r.end_speed:.3f} | {verdict} |")
    return "\n".join(rows)


def run_campaign(out: Path, progress: Callable[[str], None] = print) -> list[Result]:
    """Every case; writes ``out/report.md`` and ``out/summary.json``."""
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for case in CASES:
        for attempt in range(1, ATTEMPTS + 1):
            result = replace(run_case(case), attempts=attempt)
            if not result.disturbed:
                break
        runs = f" (run {result.attempts} of {ATTEMPTS})" if result.attempts > 1 else ""
        progress(f"{case.name:<15} {'PASS' if result.passed else 'FAIL'}  fault {_ms(result.fault_time)} ms, "
                 f"torque off {_ms(result.off_time)} ms  {result.why}{runs}")
        results.append(result)
    (out / "report.md").write_text("# Fault campaign over CANopen\n\n" + table(results) + "\n",
                                   encoding="utf-8")
    (out / "summary.json").write_text(json.dumps([{
        "case": r.case.name, "passed": r.passed, "fault_time": r.fault_time, "off_time": r.off_time,
        "peak_current": r.peak_current, "peak_speed": r.peak_speed, "end_speed": r.end_speed,
        "reason": r.reason, "why": r.why, "attempts": r.attempts} for r in results], indent=2), encoding="utf-8")
    return results
