"""The fault-injection campaign: cases, what each injects, and the verdict (pure).

A :class:`FaultCase` is one run of the closed loop over ROS (controller, simulator on the
double integrator (1), recorder, and the injector node
:mod:`ptos_servo.nodes.fault_injector`), lockstep where the case allows, realtime where the
fault is a wall-clock one. The injector drives the run on the simulator's samples: it sends
the move's target at ``move_at`` and injects at ``inject_at`` (both [s] after its first
sample), marking the instant on ``fault_injection`` (std_msgs/Header, stamp = the sample's
stamp, frame_id = the action) so the bag holds it. Where the case needs it the controller
reads ``encoder_in``, which the injector relays from the simulator's ``encoder`` (dropped,
frozen, jumped or re-stamped samples).

:func:`measure` reads a case's bag (no rclpy) and :func:`verdict` judges it: reaction time
from the injection to the first FAULT/QUICK_STOP state on ``controller_state`` and to 0 A
for good on ``motor_state`` (the simulator's truth), peak true speed and current after the
injection [rad/s, A].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from ptos_servo.drive.state import MODE_FAULT, MODE_HOLD, MODE_QUICK_STOP
from ptos_servo.supervision import (FAULT_ENCODER_JUMP, FAULT_ENCODER_STAMP, FAULT_ENCODER_TIMEOUT,
                                    FAULT_FOLLOWING_ERROR, FAULT_MULTIPLE_SOURCES, FAULT_NO_ENCODER,
                                    FAULT_STALL)
from ptos_servo.validation import spec_field, validate_fields
from ptos_sim.stepping import FAULT_MULTIPLE_MASTERS

__all__ = ["MODE_FAULT", "MODE_HOLD", "FAULT_MULTIPLE_SOURCES", "FaultCase", "FaultInjectorParams",
           "Measured", "cases", "measure", "table", "verdict"]

#: Actions the injector knows (``FaultInjectorParams.action``).
ACTIONS = ("none", "second_publisher", "silence", "no_encoder", "freeze", "jump", "stamp_back",
           "iq_command", "nan_setpoint", "quick_stop")
#: Actions that put the injector between the simulator's encoder and the controller.
RELAYED = ("silence", "no_encoder", "freeze", "jump", "stamp_back")

#: |i_q| below this counts as 0 A [A] (the double integrator reports the applied i_q* exactly).
ZERO_CURRENT = 1e-9
#: A fault's 0 A must reach the motor within this of the FAULT state [s] (a few samples).
ZERO_DELAY = 0.01


@dataclass(frozen=True)
class FaultInjectorParams:
    """The injector node's parameters (one case)."""

    action: str = spec_field("none", "what to inject", choices=ACTIONS)
    target: float = spec_field(2.0, "target of the move sent at move_at", "rad", low=-1e6, high=1e6)
    move_at: float = spec_field(0.1, "when the move's target is sent, after the first sample", "s",
                                low=0.0, high=60.0)
    inject_at: float = spec_field(0.3, "when the fault is injected, after the controller took the target", "s",
                                  low=0.0, high=60.0)
    gap: float = spec_field(0.3, "silence: how long samples are dropped", "s", low=0.0, high=60.0)
    jump: float = spec_field(50.0, "jump: added to one relayed position", "rad", low=-1e6, high=1e6)
    stamp_back: float = spec_field(0.01, "stamp_back: one relayed stamp moved back by this", "s",
                                   low=0.0, high=10.0)
    iq: float = spec_field(1e9, "iq_command: the i_q* sent to the simulator", "A", low=-1e12, high=1e12)
    duration: float = spec_field(1.0, "the injector exits this long after the injection", "s",
                                 low_open=0.0, high=600.0)
    controller_pid: int = spec_field(0, "quick_stop: the controller process to SIGINT", "1",
                                     low=0, high=2**31 - 1)

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass(frozen=True)
class Measured:
    """What a case's bag shows (times [s] from the injection; None: never)."""

    t_inject: float
    fault_time: float | None
    zero_time: float | None
    fault_bits: int
    peak_speed: float
    peak_current: float
    states: dict[str, np.ndarray]
    motor: dict[str, np.ndarray]


@dataclass(frozen=True)
class FaultCase:
    """One fault-injection run and the reaction expected of the drive."""

    name: str
    expected: str
    mode: str
    injector: Mapping[str, float | str]
    check: Callable[[Measured], tuple[bool, str]]
    controller: Mapping[str, float] = field(default_factory=dict)
    simulator: Mapping[str, float] = field(default_factory=dict)

    @property
    def action(self) -> str:
        return str(self.injector["action"])

    @property
    def relayed(self) -> bool:
        return self.action in RELAYED

    @property
    def window(self) -> float:
        """How long after the injection the run is judged [s] (to the injector's end)."""
        return float(self.injector["duration"])


def _after(m: Measured, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Masks of controller_state and motor_state samples from ``t`` after the injection on."""
    return m.states["t"] >= t, m.motor["t"] >= t


def _faulted_to_end(m: Measured, bits: int) -> tuple[bool, str]:
    """A FAULT with one of ``bits`` after the injection, kept to the end, and 0 A from
    within :data:`ZERO_DELAY` of it on."""
    after, _ = _after(m)
    modes = m.states["mode"][after]
    if m.fault_time is None or not m.fault_bits & bits:
        return False, f"no fault with bits {bits} (bits seen {m.fault_bits})"
    first = int(np.argmax(m.states["t"][after] >= m.fault_time))
    if not np.all(modes[first:] == MODE_FAULT):
        return False, "the fault did not stay latched"
    if m.zero_time is None or m.zero_time - m.fault_time > ZERO_DELAY:
        return False, "the current did not go to 0 A for good at the fault"
    return True, f"bits {m.fault_bits}"


def _check_silence(m: Measured, gap: float) -> tuple[bool, str]:
    """Faulted (timeout) and latched; once the samples are back no current is commanded
    (0 A throughout) and the rotor is not driven: it coasts, |speed| does not grow (the
    double integrator is frictionless: 0 A mid-move leaves it at its speed)."""
    ok, why = _faulted_to_end(m, FAULT_ENCODER_TIMEOUT)
    if not ok:
        return ok, why
    states, motor = _after(m, gap + 0.01)
    if not np.any(states) or not np.any(motor):
        return False, "no controller_state after the samples returned"
    speed = np.abs(m.motor["speed"][motor])
    driven = bool(np.any(np.abs(m.motor["iq"][motor]) > ZERO_CURRENT)) or speed.max() > speed[0] + 1e-6
    if driven:
        return False, "the move resumed after the samples returned"
    return True, f"stays faulted after the samples return, 0 A (coasting at {speed[0]:.0f} rad/s)"


def _check_no_encoder(m: Measured) -> tuple[bool, str]:
    modes, bits = m.states["mode"], m.states["fault_bits"].astype(int)
    if modes.size < 50 or not np.all(modes == MODE_FAULT) or not np.all(bits & FAULT_NO_ENCODER):
        return False, "not FAULT (no encoder) throughout"
    if m.peak_current > ZERO_CURRENT or m.peak_speed > 0.0:
        return False, "the motor was commanded"
    return True, "FAULT from the first state, never a command"


def _check_single_master(m: Measured) -> tuple[bool, str]:
    """The injector's publisher is a second commander: FAULT_MULTIPLE_MASTERS on every
    motor_state from the injection on, and 0 A (its 1e9 A never acts)."""
    _, motor = _after(m)
    bits = m.motor["fault_bits"][motor].astype(int)
    latched = bool(bits.size) and bool(np.all(bits & FAULT_MULTIPLE_MASTERS))
    peak = float(np.max(np.abs(m.motor["iq"][motor]))) if np.any(motor) else math.inf
    ok = latched and peak <= ZERO_CURRENT
    return ok, f"FAULT_MULTIPLE_MASTERS {'latched' if latched else 'missing'}, peak {peak:.2g} A after the injection"


def _check_nan(m: Measured, target: float) -> tuple[bool, str]:
    after, motor = _after(m)
    r = m.states["setpoint"][after]
    held = np.all(r == target) and np.all(m.states["mode"][after] != MODE_FAULT)
    moved = float(np.ptp(m.motor["angle"][motor])) if np.any(motor) else math.inf
    ok = bool(held) and moved < 0.01 * abs(target)
    return ok, f"target kept at {target:g} rad, moved {moved:.1e} rad"


def _check_soft_limit(m: Measured, limit: float) -> tuple[bool, str]:
    r = m.states["setpoint"]
    peak, final = float(np.max(m.motor["angle"])), float(m.motor["angle"][-1])
    ok = bool(np.all(r <= limit)) and abs(final - limit) <= 0.02 * limit and peak <= 1.02 * limit
    return ok, f"target clamped to {float(np.max(r)):g} rad, peak {peak:.3f}, final {final:.3f} rad"


def _check_quick_stop(m: Measured) -> tuple[bool, str]:
    """At rest (< 2 rad/s) when the current goes to 0 A, after braking over the PTOS
    stopping distance (v + J_p)^2 / (2 b alpha u_max) from the speed at the quick stop
    (:func:`ptos_servo.drive.state.stopping_distance`, the paper's gains), ±10 %."""
    from ptos_servo.core.params import PtosParams
    from ptos_servo.drive.state import stopping_distance

    if m.fault_time is None or m.zero_time is None:
        return False, "no quick stop, or never 0 A"
    start = int(np.argmax(m.motor["t"] >= m.fault_time))
    at_zero = int(np.argmax(m.motor["t"] >= m.zero_time))
    v0, x0 = float(m.motor["speed"][start]), float(m.motor["angle"][start])
    distance = float(m.motor["angle"][at_zero]) - x0
    v_zero = abs(float(m.motor["speed"][at_zero]))
    expected = stopping_distance(abs(v0), PtosParams())
    ok = v_zero < 2.0 and abs(distance - expected) <= 0.1 * expected
    braking = m.zero_time - m.fault_time
    return ok, (f"from {v0:.1f} rad/s: {v_zero:.2f} rad/s at 0 A after {distance:.2f} rad in "
                f"{1e3 * braking:.0f} ms (PTOS stopping distance {expected:.2f} rad)")


def cases() -> tuple[FaultCase, ...]:
    """The campaign's cases, in priority order (double integrator: b = 1120, u_max = 1.5 A,
    current_limit = 2.7 A)."""
    slack = {"encoder_timeout": 0.5, "following_error_window": math.inf}  # realtime stalls
    return (
        FaultCase("second_publisher", "FAULT multiple sources, 0 A, latched", "lockstep",
                  {"action": "second_publisher", "inject_at": 0.3, "duration": 2.5},
                  lambda m: _faulted_to_end(m, FAULT_MULTIPLE_SOURCES)),
        FaultCase("encoder_silent", "FAULT timeout mid-move; stays faulted, no resumed move", "lockstep",
                  {"action": "silence", "target": 20.0, "inject_at": 0.1, "gap": 0.1, "duration": 0.3},
                  lambda m: _check_silence(m, 0.1)),
        FaultCase("no_encoder", "FAULT no encoder from the start, never a command", "realtime",
                  {"action": "no_encoder", "move_at": 0.0, "inject_at": 0.0, "duration": 1.5},
                  _check_no_encoder, controller=slack),
        FaultCase("frozen_encoder", "FAULT stall / following error, then 0 A", "lockstep",
                  {"action": "freeze", "target": 100.0, "inject_at": 0.0, "duration": 0.5},
                  lambda m: _faulted_to_end(m, FAULT_STALL | FAULT_FOLLOWING_ERROR)),
        FaultCase("encoder_jump", "FAULT impossible jump, 0 A", "lockstep",
                  {"action": "jump", "target": 20.0, "inject_at": 0.1, "duration": 0.3},
                  lambda m: _faulted_to_end(m, FAULT_ENCODER_JUMP)),
        FaultCase("stamp_backwards", "FAULT stamp not increasing, 0 A", "lockstep",
                  {"action": "stamp_back", "target": 20.0, "inject_at": 0.1, "duration": 0.3},
                  lambda m: _faulted_to_end(m, FAULT_ENCODER_STAMP)),
        FaultCase("iq_1e9", "a second publisher on iq_command (1e9 A): the simulator latches 0 A",
                  "realtime", {"action": "iq_command", "inject_at": 0.3, "duration": 0.3},
                  _check_single_master, controller=slack),
        FaultCase("nan_setpoint", "rejected, the axis holds", "lockstep",
                  {"action": "nan_setpoint", "target": 2.0, "inject_at": 0.3, "duration": 0.3},
                  lambda m: _check_nan(m, 2.0)),
        FaultCase("soft_limit", "target clamped to position_max = 20 rad, brakes to it", "lockstep",
                  {"action": "none", "target": 50.0, "inject_at": 0.0, "duration": 0.6},
                  lambda m: _check_soft_limit(m, 20.0), controller={"position_max": 20.0}),
        FaultCase("quick_stop", "SIGINT at 150 rad/s: QUICK_STOP, brakes to rest, then 0 A", "lockstep",
                  {"action": "quick_stop", "target": 900.0, "inject_at": 0.3, "duration": 0.5},
                  _check_quick_stop, controller={"v_max": 150.0}),
    )


def measure(bag: Path, until: float = math.inf) -> Measured:
    """Reaction, peaks and series of a case's bag (times [s] from the injection), up to
    ``until`` [s] after the injection (the injector's end: later, the run is being stopped)."""
    from ptos_servo.analysis.bag_fields import open_bag, read_fields

    reader = open_bag(bag)
    marker = read_fields(reader, {"/fault_injection": ["stamp.sec", "stamp.nanosec"]})["/fault_injection"]
    if marker.stamp.size == 0:
        from ptos_servo.errors import BagError

        raise BagError(f"{bag}: no fault_injection marker (the injector never injected)")
    t_inject = float(marker.fields["stamp.sec"][0]) + 1e-9 * float(marker.fields["stamp.nanosec"][0])
    data = read_fields(open_bag(bag), {
        "/controller_state": ["mode", "fault_bits", "setpoint", "position", "u_applied"],
        "/motor_state": ["angle", "speed", "iq", "commands_clamped", "fault_bits"]})
    states, motor = ({"t": data[topic].stamp * 1e-9 - t_inject, **data[topic].fields}
                     for topic in ("/controller_state", "/motor_state"))
    states, motor = ({k: v[series["t"] <= until] for k, v in series.items()} for series in (states, motor))
    after = states["t"] >= 0.0
    reacting = after & np.isin(states["mode"], (MODE_FAULT, MODE_QUICK_STOP))
    fault_time = float(states["t"][np.argmax(reacting)]) if np.any(reacting) else None
    bits = int(np.bitwise_or.reduce(states["fault_bits"][after].astype(np.int64))) if np.any(after) else 0
    iq = np.abs(motor["iq"])
    nonzero = np.flatnonzero(iq > ZERO_CURRENT)
    last = nonzero[-1] + 1 if nonzero.size else 0
    zero_time = None
    if last < iq.size:  # a final run of 0 A: from the reaction (or the injection) on
        zero_time = max(float(motor["t"][last]), fault_time or 0.0)
    moving = motor["t"] >= 0.0
    peak_speed = float(np.max(np.abs(motor["speed"][moving]))) if np.any(moving) else 0.0
    peak_current = float(np.max(iq[moving])) if np.any(moving) else 0.0
    return Measured(t_inject, fault_time, zero_time, bits, peak_speed, peak_current, states, motor)


def verdict(case: FaultCase, measured: Measured) -> tuple[bool, str]:
    """PASS/FAIL of a case against its expected reaction, and why."""
    return case.check(measured)


def _ms(value: float | None) -> str:
    return "–" if value is None else f"{1e3 * value:.1f}"


def table(rows: list[tuple[FaultCase, Measured | None, bool, str]]) -> list[str]:
    """The report's markdown table."""
    lines = ["| case | mode | expected reaction | → FAULT/quick stop [ms] | → 0 A [ms] | "
             "peak speed [rad/s] | peak current [A] | result |",
             "|---|---|---|---|---|---|---|---|"]
    for case, m, passed, why in rows:
        cells = ["–"] * 4 if m is None else [_ms(m.fault_time), _ms(m.zero_time),
                                              f"{m.peak_speed:.1f}", f"{m.peak_current:.2f}"]
        lines.append(f"| {case.name} | {case.mode} | {case.expected} | " + " | ".join(cells)
                     + f" | {'PASS' if passed else 'FAIL'}: {why} |")
    return lines
