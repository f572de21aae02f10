"""The fault-injection campaign (``ptos demo --only faults``): its quickest cases over ROS.

Each case runs the real nodes (recorder, controller, injector, simulator) to a bag and is
judged from the bag (the simulator's truth on ``motor_state``); the run ends when the
injector exits, every wait is bounded (``run_case``'s timeout).
"""

from __future__ import annotations

import json

import pytest

from ptos_servo.demo.faults import cases

pytestmark = pytest.mark.ros

#: two cases run the campaign's wiring (nodes, injector, bag, report); the second-publisher
#: fault over DDS is test_nodes_drive's, and its case's judgement the pure test below
QUICK = ("encoder_silent", "nan_setpoint")


def test_the_quickest_fault_cases_pass(tmp_path) -> None:
    from ptos_servo.demo.fault_runner import run_campaign

    selected = tuple(c for c in cases() if c.name in QUICK)
    assert [c.name for c in selected] == list(QUICK)
    rows = run_campaign(tmp_path, selected)
    report = (tmp_path / "report.md").read_text(encoding="utf-8")
    for case, measured, passed, why in rows:
        assert passed, (case.name, why, report)
        assert measured is not None and (tmp_path / "bags" / case.name).is_dir()
    by_name = {c.name: m for c, m, _, _ in rows}
    # lockstep: the encoder timeout (default 20 ms = 10 samples) latches at 10 samples of
    # silence, give or take the sample the controller's watchdog runs on; 0 A at once
    silent = by_name["encoder_silent"]
    assert 0.016 <= silent.fault_time <= 0.026 and silent.zero_time - silent.fault_time <= 0.004
    assert by_name["nan_setpoint"].fault_time is None  # rejected: no fault, no quick stop
    summary = json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))
    assert [s["case"] for s in summary] == list(QUICK) and all(s["passed"] for s in summary)


def _measured(modes, bits, iq, fault_time):
    import numpy as np

    from ptos_servo.demo.faults import Measured

    t = np.arange(len(modes)) * 0.002
    states = {"t": t, "mode": np.array(modes, float), "fault_bits": np.array(bits, float)}
    motor = {"t": t, "iq": np.array(iq, float), "speed": np.zeros(len(t)), "angle": np.zeros(len(t)),
             "commands_clamped": np.zeros(len(t)), "fault_bits": np.zeros(len(t))}
    return Measured(0.0, fault_time, None, int(np.bitwise_or.reduce(np.array(bits))), 0.0, 0.0, states, motor)


def test_a_fault_must_stay_latched_and_reach_0_A() -> None:
    from dataclasses import replace

    from ptos_servo.demo.faults import FAULT_MULTIPLE_SOURCES as BIT
    from ptos_servo.demo.faults import MODE_FAULT as F
    from ptos_servo.demo.faults import MODE_HOLD as H

    case = next(c for c in cases() if c.name == "second_publisher")
    latched = _measured([H, F, F, F], [0, BIT, BIT, BIT], [1.0, 0.0, 0.0, 0.0], 0.002)
    assert not case.check(latched)[0]  # never 0 A for good (zero_time None)
    assert case.check(replace(latched, zero_time=0.002))[0]
    assert not case.check(replace(latched, zero_time=0.1))[0]  # 0 A only long after the fault
    unlatched = _measured([H, F, H, H], [0, BIT, 0, 0], [1.0, 0.0, 0.0, 0.0], 0.002)
    assert not case.check(replace(unlatched, zero_time=0.002))[0]
    wrong_bit = _measured([H, F, F, F], [0, 1, 1, 1], [1.0, 0.0, 0.0, 0.0], 0.002)
    assert not case.check(replace(wrong_bit, zero_time=0.002))[0]
