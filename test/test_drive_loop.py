"""The drive's control loop as a pure state machine (no DDS): lockstep time, seeded plants.

Every case drives :class:`ptos_servo.drive.loop.ControlLoop` sample by sample, as the node
does, on the paper's double integrator (1) or the PMSM simulator, and reads the truth from
the plant.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import pytest

from ptos_servo.core.params import PtosParams
from ptos_servo.closedloop.simulate import simulate
from ptos_servo.drive.loop import REST_SAMPLES, ControlLoop, LoopOutput
from ptos_servo.drive.state import stopping_distance
from ptos_servo.drive.monitors import FollowingErrorMonitor, StallMonitor
from ptos_servo.drive.ratelimit import DeferredLogger, RateLimitedLog
from ptos_servo.drive.state import (MODE_DISABLED, MODE_FAULT, MODE_HOLD, MODE_IDLE,
                                    MODE_QUICK_STOP, DriveState)
from ptos_servo.supervision import (FAULT_ENCODER_JUMP, FAULT_ENCODER_NONFINITE,
                                    FAULT_ENCODER_STAMP, FAULT_ENCODER_TIMEOUT,
                                    FAULT_FOLLOWING_ERROR, FAULT_MULTIPLE_SOURCES,
                                    FAULT_NO_ENCODER, FAULT_STALL, SupervisionParams)
from ptos_sim.double_integrator import DoubleIntegrator
from ptos_sim.pmsm import PmsmPlant
from log_lines import LogLines

T = 0.002
K_T = 0.712  # the paper motor's torque constant [N m/A]


class Rig:
    """A loop and a plant in lockstep: sample k at t = k T, u held over [t, t + T)."""

    def __init__(self, plant=None, params: PtosParams | None = None, **supervision) -> None:
        self.plant = plant if plant is not None else DoubleIntegrator(b=1120.0, counts_per_rev=10_000)
        self.params = params or PtosParams()
        self.log = LogLines()
        self.loop = ControlLoop(self.params, SupervisionParams(**supervision), 0.0, self.log)
        self.k = 0
        self.outputs: list[LoopOutput] = []
        self.speeds: list[float] = []

    @property
    def t(self) -> float:
        return self.k * T

    def step(self, encoder: Callable[[float], float] | None = None) -> LoopOutput:
        y = self.plant.encoder_position()
        y = encoder(y) if encoder else y
        out = self.loop.on_sample(y, self.t, self.t)
        self._advance(out)
        return out

    def missing(self) -> LoopOutput | None:
        """A period without a sample: the watchdog runs."""
        out = self.loop.watchdog(self.t)
        self._advance(out)
        return out

    def _advance(self, out: LoopOutput | None) -> None:
        u = out.u_applied if out is not None and out.command else (
            self.outputs[-1].u_applied if self.outputs and self.outputs[-1].command else 0.0)
        if out is not None:
            self.outputs.append(out)
        self.plant.advance(u, T)
        self.speeds.append(self.plant.speed)
        self.k += 1

    def run(self, seconds: float, **kw) -> list[LoopOutput]:
        return [self.step(**kw) for _ in range(round(seconds / T))]


# --- behaviour kept: the loop is the offline PTOS loop ------------------------------------
def test_a_move_equals_the_offline_core_loop() -> None:
    rig = Rig()
    rig.loop.setpoint(4 * math.pi, 0.0)
    outs = rig.run(0.4)
    reference = simulate(PtosParams(), DoubleIntegrator(b=1120.0, counts_per_rev=10_000),
                         4 * math.pi, 0.4)
    assert np.array_equal([o.u_applied for o in outs], reference.u)
    assert np.array_equal([o.mode for o in outs], reference.mode)
    assert {o.fault_bits for o in outs} == {0}


def test_hold_on_start_holds_the_first_sample_and_idle_without_it() -> None:
    held = Rig(DoubleIntegrator(b=1120.0, disturbance=lambda t: -0.24 / K_T))
    held.plant.reset(position=2.0)
    outs = held.run(0.3)
    assert held.loop.target == 2.0 and outs[-1].mode == MODE_HOLD
    assert abs(held.plant.position - 2.0) < 1e-3
    idle = Rig(DoubleIntegrator(b=1120.0, disturbance=lambda t: -0.24 / K_T), hold_on_start=False)
    outs = idle.run(0.1)
    assert {o.mode for o in outs} == {MODE_IDLE} and {o.u_applied for o in outs} == {0.0}
    assert math.isnan(outs[-1].setpoint) and idle.plant.position < -0.5
    idle.loop.setpoint(0.0, idle.t)  # the first set-point: control starts from this sample
    idle.run(0.5)
    assert abs(idle.plant.position) < 1e-3 and idle.loop.faults == 0


# --- 1. latched faults, reset ----------------------------------------------------------
def test_a_glitch_latches_until_reset_and_the_axis_then_holds_where_it_is() -> None:
    rig = Rig()
    rig.loop.setpoint(2 * math.pi, 0.0)
    rig.run(0.05)
    out = rig.step(encoder=lambda y: math.nan)
    assert (out.mode, out.fault_bits, out.u_applied) == (MODE_FAULT, FAULT_ENCODER_NONFINITE, 0.0)
    outs = rig.run(0.1)  # good samples again: still FAULT, 0 A, bits kept
    assert {(o.mode, o.fault_bits, o.u_applied) for o in outs} == {(MODE_FAULT, FAULT_ENCODER_NONFINITE, 0.0)}
    rig.loop.setpoint(0.0, rig.t)  # ignored while faulted
    assert rig.loop.target == 2 * math.pi
    ok, reason = rig.loop.reset_fault(rig.t)
    assert ok, reason
    after = len(rig.outputs)
    rig.run(0.6)
    coasted_to = rig.outputs[after].position  # the sample after the reset
    assert rig.loop.target == coasted_to != 2 * math.pi
    assert abs(rig.plant.position - coasted_to) < 0.5 and abs(rig.plant.speed) < 0.05
    assert rig.outputs[-1].mode == MODE_HOLD and rig.outputs[-1].fault_bits == 0


def test_reset_is_refused_while_the_cause_persists() -> None:
    rig = Rig()
    rig.run(0.02)
    assert rig.loop.reset_fault(rig.t) == (False, "nothing to reset: state ENABLED")
    rig.step(encoder=lambda y: math.inf)
    ok, reason = rig.loop.reset_fault(rig.t)
    assert not ok and "non-finite" in reason  # the last sample is still bad
    rig.step()
    rig.loop.set_sources(2)
    ok, reason = rig.loop.reset_fault(rig.t)
    assert not ok and "more than one publisher" in reason
    rig.loop.set_sources(0)  # the source went: within encoder_timeout of its last sample,
    ok, reason = rig.loop.reset_fault(rig.t)  # but no sample can come
    assert not ok and "timeout" in reason
    rig.loop.set_sources(1)
    for _ in range(12):  # no samples for 24 ms > encoder_timeout
        rig.missing()
    ok, reason = rig.loop.reset_fault(rig.t)
    assert not ok and "timeout" in reason
    rig.step()
    assert rig.loop.reset_fault(rig.t)[0]


def test_no_encoder_from_the_start_is_a_visible_fault_that_clears_at_the_first_sample() -> None:
    rig = Rig()
    outs = [rig.missing() for _ in range(15)]
    timeout = SupervisionParams().encoder_timeout
    assert all(o is None for k, o in enumerate(outs) if k * T < timeout - 1e-9)
    assert all(o is not None and (o.mode, o.fault_bits, o.command) == (MODE_FAULT, FAULT_NO_ENCODER, False)
               for k, o in enumerate(outs) if k * T > timeout + 1e-9)
    out = rig.step()
    assert (out.mode, out.fault_bits) == (MODE_HOLD, 0)
    assert ("info", "fault cleared: no encoder sample since start") in rig.log.lines


def test_after_an_encoder_timeout_the_axis_stays_faulted_when_samples_return() -> None:
    rig = Rig()
    rig.loop.setpoint(8 * math.pi, 0.0)
    rig.run(0.05)
    for _ in range(15):
        rig.missing()
    outs = rig.run(0.3)
    assert {(o.mode, o.fault_bits, o.u_applied) for o in outs} == {(MODE_FAULT, FAULT_ENCODER_TIMEOUT, 0.0)}
    coasting = rig.plant.speed
    assert rig.loop.reset_fault(rig.t)[0]
    rig.run(1.0)
    # it held where it was (braking from the coasting speed), it did not resume the old move
    assert coasting > 50.0 and rig.loop.target > 8 * math.pi + 10.0
    assert abs(rig.plant.speed) < 0.05 and abs(rig.plant.position - rig.loop.target) < 0.01


# --- 2. one encoder source -------------------------------------------------------------
@pytest.mark.parametrize("stamp_of", [lambda t: t - 0.01, lambda t: t - T, lambda t: 0.0])
def test_stamps_backwards_or_repeated_latch(stamp_of) -> None:
    rig = Rig()
    rig.run(0.02)
    out = rig.loop.on_sample(rig.plant.encoder_position(), stamp_of(rig.t), rig.t)
    assert out.fault_bits == FAULT_ENCODER_STAMP and out.mode == MODE_FAULT
    assert rig.run(0.02)[-1].fault_bits == FAULT_ENCODER_STAMP


def test_a_second_source_latches_and_interleaved_samples_are_caught_without_the_count() -> None:
    rig = Rig()
    rig.run(0.02)
    rig.loop.set_sources(2)
    assert rig.step().fault_bits == FAULT_MULTIPLE_SOURCES
    # a replayed bag interleaved with the live encoder (the graph count not yet updated)
    other = Rig()
    other.loop.setpoint(1.0, 0.0)
    other.run(0.02)
    out = other.loop.on_sample(50.0, other.t - 1.5 * T, other.t)  # an old stamp, far away
    assert out.fault_bits & FAULT_ENCODER_STAMP and out.u_applied == 0.0


def test_a_jump_latches_and_a_persisting_offset_stays_faulted() -> None:
    rig = Rig()
    rig.run(0.02)
    assert rig.step(encoder=lambda y: y + 50.0).fault_bits == FAULT_ENCODER_JUMP
    outs = rig.run(0.2, encoder=lambda y: y + 50.0)
    assert {o.mode for o in outs} == {MODE_FAULT} and {o.u_applied for o in outs} == {0.0}


def test_a_small_constant_offset_is_a_following_error() -> None:
    """1.5 rad appearing at once: less than max_speed T = 2 rad (not a jump), outside the
    1 rad following-error window."""
    rig = Rig()
    rig.loop.setpoint(2 * math.pi, 0.0)
    rig.run(0.05)
    out = rig.step(encoder=lambda y: y + 1.5)
    assert out.fault_bits == FAULT_FOLLOWING_ERROR and out.u_applied == 0.0


# --- 3. following error and stall -----------------------------------------------------
def test_frozen_encoder_with_a_far_target_faults_within_stall_time() -> None:
    rig = Rig()
    rig.run(0.02)
    frozen = rig.plant.encoder_position()
    rig.loop.setpoint(100.0, rig.t)
    outs = rig.run(0.5, encoder=lambda y: frozen)
    faulted = next(i for i, o in enumerate(outs) if o.mode == MODE_FAULT)
    assert outs[faulted].fault_bits & (FAULT_STALL | FAULT_FOLLOWING_ERROR)
    assert faulted * T <= 0.2 + 2 * T
    assert {o.u_applied for o in outs[faulted:]} == {0.0}


def test_stall_against_a_blocked_axis_not_the_following_model() -> None:
    rig = Rig(DoubleIntegrator(b=1e-9), following_error_window=math.inf, stall_time=0.1)
    rig.loop.setpoint(10.0, 0.0)
    outs = rig.run(0.3)
    faulted = next(i for i, o in enumerate(outs) if o.mode == MODE_FAULT)
    assert outs[faulted].fault_bits == FAULT_STALL
    assert 0.1 <= faulted * T <= 0.1 + 3 * T


def test_stall_monitor_resets_on_motion_and_below_saturation() -> None:
    s = StallMonitor(1.5, 0.1, 0.01)
    assert not s.stalled(0.0, 1.5, 0.0)
    assert not s.stalled(0.005, 1.5, 0.09)
    assert not s.stalled(0.02, -1.5, 0.095)  # moved: a new anchor
    assert not s.stalled(0.02, 1.5, 0.19)
    assert s.stalled(0.02, 1.5, 0.195)
    assert not s.stalled(0.02, 1.0, 0.2)


def test_following_model_tracks_the_double_integrator_exactly() -> None:
    """Exact for the nominal plant, also over irregular intervals (a realtime timer)."""
    m = FollowingErrorMonitor(1120.0, 30.0)
    plant = DoubleIntegrator(b=1120.0)
    m.reset(0.0)
    rng = np.random.default_rng(7)
    dt = T
    for k in range(200):
        u = 1.5 if k < 100 else -1.5
        assert abs(m.error(plant.position, dt)) < 1e-9
        m.advance(u, 0.0)
        dt = T * rng.uniform(0.5, 3.0)
        plant.advance(u, dt)


def test_following_error_sees_an_offset_and_forgets_slow_drift() -> None:
    m = FollowingErrorMonitor(1120.0, 30.0)
    m.reset(0.0)
    assert m.error(0.8, T) == pytest.approx(0.8)
    errors = [m.error(0.8, T) for _ in range(500)]  # 1 s later the offset is followed
    assert abs(errors[-1]) < 1e-3


def _paper_runs():
    di = lambda: DoubleIntegrator(b=1120.0, counts_per_rev=10_000)  # noqa: E731
    for target in (2, 4, 8, 16):
        for v_max in (math.inf, 100.0):
            yield f"table2 {target}pi v_m={v_max}", di, PtosParams(v_max=v_max), target * math.pi, 0.7
    for target in (1, 2, 4):
        yield f"fig9 {target}pi", PmsmPlant, PtosParams(), target * math.pi, 0.4
    for load in (0.1, 0.24, 0.64):
        yield f"fig10 T_L={load}", lambda load=load: PmsmPlant(load=load), PtosParams(), 2 * math.pi, 0.4
    for load in (0.1, 0.24):
        for v_max in (100.0, 60.0):
            yield (f"fig11 T_L={load} v_m={v_max}", lambda load=load: PmsmPlant(load=load),
                   PtosParams(v_max=v_max), 4 * math.pi, 0.6)
    for b in (840.0, 1400.0):
        for target in (1, 4):
            yield (f"fig14 b={b} {target}pi", lambda: PmsmPlant(load=0.1), PtosParams(b=b),
                   target * math.pi, 0.5)


@pytest.mark.parametrize("name, make_plant, params, target, seconds",
                         list(_paper_runs()), ids=[r[0] for r in _paper_runs()])
def test_default_supervision_never_trips_on_the_papers_runs(name, make_plant, params, target,
                                                            seconds) -> None:
    """Out and back (a reversal at full speed included), the loop's defaults raise nothing
    and the following error stays below 40 % of its window."""
    rig = Rig(make_plant(), params)
    rig.loop.setpoint(target, 0.0)
    errors = []
    for k in range(round(2 * seconds / T)):
        if k == round(seconds / T):
            rig.loop.setpoint(0.0, rig.t)
        rig.step()
        errors.append(abs(rig.loop.following_error))
    assert {o.fault_bits for o in rig.outputs} == {0}, name
    assert max(errors) < 0.4 * SupervisionParams().following_error_window, (name, max(errors))
    assert abs(rig.plant.position) < 0.02 * target


# --- 5. quick stop -------------------------------------------------------------------------
def test_quick_stop_brakes_to_rest_then_0_A_where_coasting_would_run_on() -> None:
    rig = Rig()
    rig.loop.setpoint(16 * math.pi, 0.0)
    rig.run(0.15)
    v0, y0 = rig.plant.speed, rig.plant.position
    assert v0 > 100.0
    bound = rig.loop.quick_stop(rig.t)
    assert bound == SupervisionParams().quick_stop_time
    # the target: the stopping point from the last sample's y and v_hat (one sample back)
    assert rig.loop.target == pytest.approx(y0 + stopping_distance(v0, PtosParams()), abs=1.5)
    # on the PTOS curve: no harder than alpha u_max (the J_p offset of (4) adds a little)
    assert v0 ** 2 / (2 * 1120.0 * 0.95 * 1.5) < stopping_distance(v0, PtosParams()) < 1.3 * v0 ** 2 / (2 * 1120.0 * 0.95 * 1.5)
    n = 0
    while not rig.loop.stop_done():
        out = rig.step()
        assert out.mode in (MODE_QUICK_STOP, MODE_DISABLED)
        n += 1
        assert n * T <= bound
    assert abs(rig.plant.speed) < 1.0 and abs(rig.plant.position - rig.loop.target) < 0.1
    # braking time close to the physical minimum v0 / (b u_max) (PTOS brakes at alpha u_max)
    assert n * T <= v0 / (1120.0 * 1.5 * 0.95) + 0.1
    assert n >= REST_SAMPLES
    outs = rig.run(0.2)
    assert {(o.mode, o.u_applied) for o in outs} == {(MODE_DISABLED, 0.0)}
    assert rig.loop.state is DriveState.DISABLED
    assert rig.loop.setpoint(0.0, rig.t) == rig.loop.target  # ignored while disabled
    assert rig.loop.reset_fault(rig.t)[0]  # re-enable: holds where it is
    assert rig.step().mode == MODE_HOLD


def test_quick_stop_at_rest_is_done_within_a_few_samples_and_a_fault_stays_0_A() -> None:
    rig = Rig()
    rig.run(0.05)
    assert rig.loop.quick_stop(rig.t) == 0.0  # at rest: 0 A at once
    assert rig.loop.stop_done() and rig.step().mode == MODE_DISABLED
    faulted = Rig()
    faulted.run(0.02)
    faulted.step(encoder=lambda y: math.nan)
    assert faulted.loop.quick_stop(faulted.t) == 0.0 and faulted.loop.stop_done()
    assert faulted.loop.state is DriveState.FAULT


def test_quick_stop_is_bounded_by_quick_stop_time() -> None:
    rig = Rig(quick_stop_time=0.05)
    rig.loop.setpoint(16 * math.pi, 0.0)
    rig.run(0.15)
    rig.loop.quick_stop(rig.t)
    outs = rig.run(0.06)
    assert rig.loop.stop_done() and outs[-1].mode == MODE_DISABLED


# --- 6. soft limits during motion ----------------------------------------------------------
def test_target_outside_limits_is_clamped_with_a_rate_limited_warning() -> None:
    rig = Rig(position_max=5.0)
    assert rig.loop.setpoint(60.0, 0.0) == 5.0
    for _ in range(100):
        rig.loop.setpoint(60.0, 0.0)
    warnings = [t for level, t in rig.log.lines if level == "warning"]
    assert len(warnings) == 5 and "clamped to 5.0" in warnings[0]  # a burst of 5, then quiet
    assert rig.loop.setpoint(math.nan, 0.0) == 5.0  # non-finite: rejected, target kept


def test_lowering_position_max_mid_move_brakes_to_the_new_limit() -> None:
    rig = Rig()
    rig.loop.setpoint(16 * math.pi, 0.0)
    rig.run(0.1)
    limit = rig.plant.position + 15.0  # braking from 170 rad/s takes 9 rad
    rig.loop.configure(supervision=SupervisionParams(position_max=limit), now=rig.t)
    assert rig.loop.target == limit
    rig.run(0.5)
    assert max(o.position for o in rig.outputs) < limit + 0.01 * 15.0  # PTOS overshoot
    assert abs(rig.plant.position - limit) < 0.01
    assert any("clamped" in t for _, t in rig.log.lines)


# --- 8. set-point floods ---------------------------------------------------------------------
def test_a_setpoint_flood_logs_a_line_a_second() -> None:
    rig = Rig()
    for k in range(10_000):  # 10,000 set-points in one second
        rig.loop.setpoint(1.0 + 1e-4 * k, k * 1e-4)
    targets = [t for level, t in rig.log.lines if t.startswith("target")]
    assert len(targets) == 5 and rig.loop.target == pytest.approx(1.9999)
    rig.loop.setpoint(0.5, 1.0)
    assert rig.log.lines[-1][1].endswith("(9995 similar lines suppressed)")


def test_a_short_sequence_of_setpoints_is_logged_in_full() -> None:
    rig = Rig()
    for k, r in enumerate((3.1416, 0.0, -3.1416)):
        rig.loop.setpoint(r, 0.3 * k)
    assert [t for _, t in rig.log.lines] == ["target 3.1416 rad", "target 0.0 rad", "target -3.1416 rad"]


def test_rate_limited_log_per_key() -> None:
    log = LogLines()
    r = RateLimitedLog(log, 1.0, burst=2)
    assert r.say("a", "info", "x", 0.0) and r.say("a", "info", "x", 0.1)
    assert not r.say("a", "info", "x", 0.5)
    assert r.say("b", "error", "y", 0.5) and r.say("a", "info", "x", 1.0)
    assert log.lines == [("info", "x"), ("info", "x"), ("error", "y"),
                         ("info", "x (1 similar lines suppressed)")]


def test_deferred_logger_writes_held_lines_after_the_hold():
    """The controller node holds the loop's lines while it answers a sample (written after
    the command is out); outside a hold they go straight through, in order."""
    log = LogLines()
    deferred = DeferredLogger(log)
    deferred.info("before")
    assert log.lines == [("info", "before")]
    deferred.hold()
    deferred.warning("target clamped")
    deferred.info("target 1.0 rad")
    assert log.lines == [("info", "before")]  # held
    deferred.release()
    assert log.lines == [("info", "before"), ("warning", "target clamped"),
                         ("info", "target 1.0 rad")]
    deferred.release()  # nothing held: nothing written twice
    deferred.error("after")
    assert log.lines[-1] == ("error", "after") and len(log.lines) == 4
