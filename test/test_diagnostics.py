"""Loop health and the /diagnostics status rules on synthetic inputs (pure, no DDS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ptos_servo.diagnostics import (ERROR, OK, WARN, FaultTimes, LoopHealth, Summary,
                                    drive_status, p99, simulator_status)
from ptos_servo.drive.joint import EncoderInput, JointSelector
from ptos_servo.drive.ratelimit import RateLimitedLog
from ptos_servo.supervision import FAULT_ENCODER_TIMEOUT, FAULT_NAMES, FAULT_STALL
from ptos_sim.stepping import FAULT_COMMAND_TIMEOUT
from ptos_sim.stepping import FAULT_NAMES as SIM_FAULT_NAMES
from log_lines import LogLines

T = 0.002


def test_p99_is_the_nearest_rank() -> None:
    # rank ceil(0.99 n) of the sorted values
    assert p99(np.arange(1.0, 101.0)) == 99.0
    assert p99(np.arange(1.0, 1001.0)) == 990.0
    assert p99(np.arange(1.0, 1002.0)) == 991.0  # ceil(990.99) = 991
    assert p99([5.0]) == 5.0
    assert math.isnan(p99([]))
    values = np.random.default_rng(0).permutation(np.arange(1.0, 501.0))
    assert p99(values) == 495.0


def _steady(health: LoopHealth, start: float, n: int, latency: float = 0.0005) -> float:
    for k in range(n):
        t = start + k * T
        health.sample(t)
        health.command(t + latency, latency, 0.1, False)
    return start + (n - 1) * T


def test_the_window_keeps_the_last_second() -> None:
    health = LoopHealth(T)
    end = _steady(health, 0.0, 2000)  # 4 s at 500 Hz
    s = health.summary(end + 0.0005)
    # samples in (end + 0.0005 - 1, end + 0.0005]: the 500 samples of the last second
    assert s.samples == 500 and s.commands == 500
    assert s.period_p99 == pytest.approx(T, rel=1e-9)
    assert s.latency_p99 == pytest.approx(0.0005) and s.late == 0
    empty = health.summary(end + 10.0)
    assert empty.samples == 0 and empty.commands == 0 and empty.peak_current == 0.0
    assert math.isnan(empty.period_p99) and math.isnan(empty.latency_p99)


def test_closed_form_period_and_latency_percentiles() -> None:
    """490 intervals of T and 4 of 3 T: the p99 (rank ceil(0.99 * 494) = 490) is T; 6 more
    of 3 T, 500 intervals: rank 495 is among the 10 long ones, 3 T. 5 late commands of 100:
    the p99 latency (rank 99) is a late one."""
    health = LoopHealth(T, window=10.0)
    t = 0.0
    health.sample(t)
    for gap in [T] * 490 + [3 * T] * 4:
        t += gap
        health.sample(t)
    s = health.summary(t)
    assert s.samples == 495 and s.period_p99 == pytest.approx(T)
    for _ in range(6):
        t += 3 * T
        health.sample(t)
    assert health.summary(t).period_p99 == pytest.approx(3 * T)

    commands = LoopHealth(T)
    for k in range(100):
        latency = 0.003 if k % 20 == 0 else 0.001  # 5 of 100 late (> T)
        commands.command(k * 0.005, latency, 0.0, False)
    s = commands.summary(0.495)
    assert (s.commands, s.late) == (100, 5) and s.late_fraction == 0.05
    assert s.latency_p99 == 0.003  # rank 99 of 100: among the 5 late


def test_fault_times_keep_the_first_raise_until_cleared() -> None:
    faults = FaultTimes()
    faults.update(FAULT_ENCODER_TIMEOUT, 1.0)
    faults.update(FAULT_ENCODER_TIMEOUT | FAULT_STALL, 2.0)
    faults.update(FAULT_ENCODER_TIMEOUT | FAULT_STALL, 3.0)
    assert faults.active == {FAULT_ENCODER_TIMEOUT: 1.0, FAULT_STALL: 2.0}
    faults.update(0, 4.0)
    assert faults.active == {}
    faults.update(FAULT_STALL, 5.0)
    assert faults.active == {FAULT_STALL: 5.0}


def _drive(summary: Summary, faults: FaultTimes | None = None, realtime: bool = True, mode: int = 3):
    return drive_status(mode=mode, faults=faults or FaultTimes(), summary=summary,
                        names=FAULT_NAMES, period=T, realtime=realtime, d_hat=-0.2, u_max=1.5,
                        current_limit=2.7, position=1.0, target=1.0, joint="")


GOOD = Summary(samples=500, period_p99=T, commands=500, late=0, latency_p99=0.0005,
               peak_current=0.3, saturated=0, rejected=0)


def test_drive_status_ok_names_the_mode_and_carries_the_values() -> None:
    status = _drive(GOOD)
    assert (status.level, status.message) == (OK, "HOLD")
    values = dict(status.values)
    assert values["mode"] == "HOLD" and values["samples (last 1 s)"] == "500"
    assert values["sample period p99 [ms]"] == "2" and values["command latency p99 [ms]"] == "0.5"
    assert values["disturbance estimate d_hat [A]"] == "-0.2"
    assert values["current margin to u_max [A]"] == "1.2"
    assert values["current margin to current_limit [A]"] == "2.4"
    assert values["late commands (latency > T)"] == "0"


def test_a_latched_fault_is_an_error_with_its_first_time() -> None:
    faults = FaultTimes()
    faults.update(FAULT_ENCODER_TIMEOUT, 12.3456)
    status = _drive(GOOD._replace(late=400), faults, mode=4)
    assert status.level == ERROR and status.message == "FAULT: encoder timeout"
    assert dict(status.values)["fault: encoder timeout"] == "first raised at t = 12.346 s"


@pytest.mark.parametrize("change, fragment", [
    ({"late": 6}, "6 of 500 commands late"),  # 1.2 % > 1 %
    ({"period_p99": 2.5 * T}, "sample period p99 5 ms > 2 T"),
    ({"samples": 0, "period_p99": math.nan, "commands": 0}, "no encoder sample"),
    ({"saturated": 260}, "current at u_max in 52% of the commands"),
    ({"rejected": 3}, "3 encoder messages without the selected joint"),
])
def test_warnings(change: dict, fragment: str) -> None:
    status = _drive(GOOD._replace(**change))
    assert status.level == WARN and fragment in status.message, status.message


def test_thresholds_are_not_warnings_and_lockstep_timing_is_not_judged() -> None:
    assert _drive(GOOD._replace(late=5)).level == OK  # 1 % exactly
    assert _drive(GOOD._replace(period_p99=2 * T)).level == OK
    assert _drive(GOOD._replace(saturated=250)).level == OK  # a PTOS move saturates by design
    lockstep = GOOD._replace(late=500, period_p99=0.1)
    assert _drive(lockstep, realtime=False).level == OK


def test_simulator_status() -> None:
    faults = FaultTimes()
    kwargs = dict(mode="realtime", plant="pmsm", names=SIM_FAULT_NAMES, period=T, iq_ref=1.0,
                  current_limit=2.7, disturbance=-0.337, load_torque=0.24, clamped_total=0,
                  rejected_total=0)
    ok = simulator_status(faults=faults, summary=GOOD._replace(peak_current=1.5), **kwargs)
    assert (ok.level, ok.message) == (OK, "realtime, pmsm")
    assert dict(ok.values)["current limit margin [A]"] == "1.2"
    assert dict(ok.values)["disturbance (true) [A]"] == "-0.337"
    clamped = simulator_status(faults=faults, summary=GOOD._replace(saturated=2, peak_current=3.0),
                               **kwargs)
    assert clamped.level == WARN and "2 commands clamped at current_limit" in clamped.message
    assert dict(clamped.values)["current limit margin [A]"] == "-0.3"
    faults.update(FAULT_COMMAND_TIMEOUT, 4.0)
    error = simulator_status(faults=faults, summary=GOOD, **kwargs)
    assert error.level == ERROR and "command_timeout" in error.message


# --- the encoder joint ----------------------------------------------------------------------


def _selector(joint: str) -> tuple[JointSelector, LogLines]:
    lines = LogLines()
    return JointSelector(EncoderInput(joint_name=joint).joint_name, RateLimitedLog(lines, 1.0)), lines


def test_the_default_is_the_only_or_first_joint() -> None:
    selector, lines = _selector("")
    assert selector.position(["rotor"], [1.5], 0.0) == 1.5 and lines.lines == []
    assert selector.position(["a", "b"], [2.0, 3.0], 0.0) == 2.0
    assert selector.position(["a", "b"], [2.5, 3.0], 0.0) == 2.5
    assert lines.lines == [("info", "encoder: 2 joints in the message; using the first, 'a' "
                            "(set joint_name to choose)")]  # once
    assert math.isnan(selector.position([], [], 0.0))  # as before: a non-finite sample


def test_a_named_joint_is_selected_wherever_it_is() -> None:
    selector, lines = _selector("axis2")
    assert selector.position(["axis1", "axis2", "axis3"], [1.0, 2.0, 3.0], 0.0) == 2.0
    assert selector.position(["axis2", "axis1"], [4.0, 5.0], 0.0) == 4.0  # order changed
    assert selector.missing == 0 and lines.lines == []


def test_an_absent_joint_is_no_sample_and_a_rate_limited_error() -> None:
    selector, lines = _selector("axis2")
    for k in range(100):  # 100 messages in 0.2 s
        assert selector.position(["axis1"], [1.0], k * 0.002) is None
    assert selector.position(["axis1", "axis2"], [1.0], 0.2) is None  # name without position
    assert selector.missing == 101
    errors = [text for level, text in lines.lines if level == "error"]
    assert len(errors) == 5 and all("without joint 'axis2'" in e and "no sample" in e for e in errors)
    assert "names ['axis1']" in errors[0]
    assert selector.position(["axis1"], [1.0], 1.5) is None  # the next window: logged, with the count
    assert "similar lines suppressed" in lines.lines[-1][1]
