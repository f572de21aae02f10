"""Encoder supervision, set-point limits, fault edges, set-point schedules (pure, no rclpy)."""

from __future__ import annotations

import math

import pytest

from ptos_servo.errors import ParameterError
from ptos_servo.setpoints import sequence, square
from ptos_servo.supervision import (FAULT_ENCODER_JUMP, FAULT_ENCODER_NONFINITE,
                                    FAULT_ENCODER_STAMP, FAULT_ENCODER_TIMEOUT, FAULT_NONE,
                                    EncoderSupervisor, FaultEdges, SupervisionParams,
                                    clamp_to_limits, describe_faults, setpoint_rejection)

T = 0.002


def test_defaults_are_valid_and_sample_triggered() -> None:
    p = SupervisionParams()
    assert p.trigger == "sample"
    assert p.position_min < 0.0 < p.position_max


@pytest.mark.parametrize("change, name", [
    ({"trigger": "interrupt"}, "trigger"),
    ({"encoder_timeout": 0.0}, "encoder_timeout"),
    ({"encoder_timeout": math.nan}, "encoder_timeout"),
    ({"max_speed": math.inf}, "max_speed"),
    ({"position_min": 5.0, "position_max": 1.0}, "position_min"),
])
def test_invalid_parameters_name_the_parameter(change: dict, name: str) -> None:
    with pytest.raises(ParameterError, match=name):
        SupervisionParams(**change)


@pytest.mark.parametrize("r", [math.nan, math.inf, -math.inf])
def test_bad_setpoints_rejected(r: float) -> None:
    p = SupervisionParams(position_min=-10.0, position_max=10.0)
    assert setpoint_rejection(r, p) is not None


@pytest.mark.parametrize("r, limited", [(0.0, 0.0), (10.0, 10.0), (-10.0, -10.0), (math.pi, math.pi),
                                        (10.5, 10.0), (-1e9, -10.0)])
def test_finite_setpoints_accepted_and_clamped_to_the_soft_limits(r: float, limited: float) -> None:
    """Issue 11.6: outside [position_min, position_max] a target is clamped, not rejected."""
    p = SupervisionParams(position_min=-10.0, position_max=10.0)
    assert setpoint_rejection(r, p) is None
    assert clamp_to_limits(r, p) == limited


def test_nonfinite_sample_is_a_fault_and_not_a_reference() -> None:
    s = EncoderSupervisor(SupervisionParams(max_speed=100.0), T)
    assert s.sample(0.0, 0.0, 0.0) == FAULT_NONE
    assert s.sample(math.nan, T, T) == FAULT_ENCODER_NONFINITE
    # judged against the last good sample two periods back: 0.35 rad <= 100 * 0.004
    assert s.sample(0.35, 2 * T, 2 * T) == FAULT_NONE


def test_jump_limit_is_max_speed_times_elapsed_time() -> None:
    s = EncoderSupervisor(SupervisionParams(max_speed=100.0), T)
    s.sample(1.0, 0.0, 0.0)
    assert s.sample(1.0 + 100.0 * T * 1.01, T, T) == FAULT_ENCODER_JUMP
    s = EncoderSupervisor(SupervisionParams(max_speed=100.0), T)
    s.sample(1.0, 0.0, 0.0)
    assert s.sample(1.0 + 100.0 * T * 0.99, T, T) == FAULT_NONE


@pytest.mark.parametrize("stamp", [0.0, 1.0, 0.5])
def test_stamps_not_after_the_previous_one_are_faults(stamp: float) -> None:
    s = EncoderSupervisor(SupervisionParams(), T)
    assert s.sample(0.0, 1.0, 1.0) == FAULT_NONE
    assert s.sample(0.0, stamp, 1.002) == FAULT_ENCODER_STAMP
    assert s.sample(0.0, 1.004, 1.004) == FAULT_NONE


def test_fault_bits_equal_the_message_constants() -> None:
    """The Python constants are the ControllerState .msg constants (modes and fault bits)."""
    from pathlib import Path

    import ptos_servo.drive.state as state
    import ptos_servo.supervision as supervision

    msg = Path(__file__).resolve().parent.parent / "msg_defs" / "msg" / "ControllerState.msg"
    constants = {}
    for line in msg.read_text().splitlines():
        words = line.split("#")[0].split()
        if len(words) == 2 and "=" in words[1]:
            name, value = words[1].split("=")
            constants[name] = int(value)
    ours = {name: getattr(module, name) for module in (state, supervision) for name in dir(module)
            if name.startswith(("MODE_", "FAULT_")) and isinstance(getattr(module, name), int)}
    assert ours == constants
    bits = [v for k, v in constants.items() if k.startswith("FAULT_") and v]
    assert all(b & (b - 1) == 0 for b in bits) and len(set(bits)) == len(bits)
    assert set(supervision.FAULT_NAMES) == set(bits)


def test_a_glitch_faults_one_sample_then_tracking_resumes() -> None:
    s = EncoderSupervisor(SupervisionParams(max_speed=100.0), T)
    s.sample(0.0, 0.0, 0.0)
    assert s.sample(50.0, T, T) == FAULT_ENCODER_JUMP
    assert s.sample(0.1, 2 * T, 2 * T) == FAULT_NONE


def test_forget_accepts_any_position_after_a_restart() -> None:
    s = EncoderSupervisor(SupervisionParams(max_speed=100.0), T)
    s.sample(6.0, 5.0, 5.0)
    s.forget()
    assert s.sample(0.0, 0.0, 6.0) == FAULT_NONE  # simulator restarted at 0 rad, t = 0


def test_timeout_only_after_a_first_sample_and_after_the_timeout() -> None:
    s = EncoderSupervisor(SupervisionParams(encoder_timeout=0.01), T)
    assert not s.timed_out(100.0)
    s.sample(0.0, 1.0, 1.0)
    assert not s.timed_out(1.0099)
    assert s.timed_out(1.0101)
    s.sample(0.0, 1.02, 1.02)
    assert not s.timed_out(1.025)


def test_fault_edges_report_each_fault_once() -> None:
    edges = FaultEdges()
    assert edges.update(FAULT_ENCODER_TIMEOUT) == (FAULT_ENCODER_TIMEOUT, 0)
    assert edges.update(FAULT_ENCODER_TIMEOUT) == (0, 0)
    assert edges.update(FAULT_ENCODER_JUMP) == (FAULT_ENCODER_JUMP, FAULT_ENCODER_TIMEOUT)
    assert edges.update(FAULT_NONE) == (0, FAULT_ENCODER_JUMP)
    assert describe_faults(FAULT_ENCODER_TIMEOUT | FAULT_ENCODER_JUMP) == (
        "encoder timeout, impossible encoder jump")


def test_sequence_and_square_schedules() -> None:
    assert sequence([0.0, 3.14, 0.0], 0.5) == ([(0.0, 0.0), (0.5, 3.14), (1.0, 0.0)], 1.5)
    events, end = square(6.283, 1.0, 3)
    assert events == [(0.5 * i, 6.283 if i % 2 == 0 else 0.0) for i in range(6)]
    assert end == 3.0


@pytest.mark.parametrize("make", [
    lambda: sequence([], 1.0), lambda: sequence([math.nan], 1.0), lambda: sequence([1.0], 0.0),
    lambda: square(1.0, 1.0, 0), lambda: square(math.inf, 1.0, 1), lambda: square(1.0, -1.0, 2),
])
def test_bad_schedules_raise(make) -> None:
    with pytest.raises(ParameterError):
        make()


def test_fault_report_logs_raise_and_clear_once() -> None:
    class Log:
        def __init__(self) -> None:
            self.lines: list[str] = []

        def error(self, text: str) -> None:
            self.lines.append("E " + text)

        def info(self, text: str) -> None:
            self.lines.append("I " + text)

    log, edges = Log(), FaultEdges()
    for bits in (FAULT_ENCODER_TIMEOUT, FAULT_ENCODER_TIMEOUT, FAULT_NONE, FAULT_NONE):
        edges.report(bits, log, consequence=": 0 A")
    assert log.lines == ["E FAULT: encoder timeout: 0 A", "I fault cleared: encoder timeout"]


def test_hold_on_start_must_be_a_bool() -> None:
    from ptos_servo.errors import ParameterError
    from ptos_servo.supervision import SupervisionParams

    assert SupervisionParams().hold_on_start is True
    with pytest.raises(ParameterError, match="hold_on_start"):
        SupervisionParams(hold_on_start=1)
