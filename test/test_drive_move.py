"""The MoveTo goal tracker (pure, no DDS) against the analysis of the same run.

A :class:`ControlLoop` on the paper's double integrator (1) or the PMSM simulator, stepped
sample by sample as the controller node does; the goal's target is handed to the loop
between two samples (as the action server does) and the tracker sees every output. Its
settling time must be exactly ``ptos analyze``'s (:func:`ptos_servo.analysis.moves.analyze`
on the run's outputs) and the offline core loop's (:func:`ptos_servo.closedloop.simulate.simulate`
with :func:`ptos_servo.core.metrics.move_metrics`): the same samples, the same metric.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ptos_servo.analysis.moves import analyze
from ptos_servo.analysis.run_data import RunData
from ptos_servo.core.metrics import move_metrics
from ptos_servo.core.params import PtosParams
from ptos_servo.closedloop.simulate import simulate
from ptos_servo.drive.loop import ControlLoop, LoopOutput
from ptos_servo.drive.move import (DEFAULT_TIMEOUT, ERROR_FAULT, ERROR_NONE, ERROR_NOT_ENABLED,
                                   ERROR_PREEMPTED, ERROR_TIMEOUT, FEEDBACK_PERIOD, SETTLE_HOLD,
                                   MoveGoal, MoveResult, MoveTracker)
from ptos_servo.errors import ParameterError
from ptos_servo.supervision import FAULT_ENCODER_JUMP, FAULT_NAMES, SupervisionParams
from ptos_sim.double_integrator import DoubleIntegrator

T = 0.002


class Axis:
    """Loop and plant in lockstep (sample k at t = k T); a tracker fed every output."""

    def __init__(self, params: PtosParams | None = None, plant=None) -> None:
        self.params = params or PtosParams()
        self.plant = plant or DoubleIntegrator(b=1120.0, counts_per_rev=10_000)
        self.loop = ControlLoop(self.params, SupervisionParams(), 0.0)
        self.k = 0
        self.outputs: list[LoopOutput] = []
        self.tracker: MoveTracker | None = None
        self.result: MoveResult | None = None
        self.feedback: list = []

    def step(self, y: float | None = None) -> LoopOutput:
        t = self.k * T
        out = self.loop.on_sample(self.plant.encoder_position() if y is None else y, t, t)
        self.outputs.append(out)
        self.plant.advance(out.u_applied if out.command else 0.0, T)
        self.k += 1
        if self.tracker is not None and self.result is None:
            self.result = self.tracker.sample(out, t)
            fb = self.tracker.feedback(t)
            if fb is not None:
                self.feedback.append(fb)
        return out

    def goal(self, goal: MoveGoal) -> MoveTracker:
        """Between two samples, as the server does: the target to the loop, a tracker."""
        r = self.loop.setpoint(goal.target, self.k * T)
        assert r is not None
        self.tracker, self.result, self.feedback = MoveTracker(goal, r), None, []
        return self.tracker

    def run(self, seconds: float) -> None:
        for _ in range(round(seconds / T)):
            self.step()

    def run_data(self) -> RunData:
        o = self.outputs
        return RunData(t=np.arange(len(o)) * T, r=[x.setpoint for x in o], y=[x.position for x in o],
                       v_hat=[x.v_hat for x in o], d_hat=[x.d_hat for x in o],
                       u=[x.u_applied for x in o], mode=[x.mode for x in o])


@pytest.mark.parametrize("target", [math.pi, 2 * math.pi, 4 * math.pi, -3.0])
def test_settling_time_equals_the_analysis_and_the_offline_loop(target: float) -> None:
    axis = Axis()
    axis.run(0.05)  # holding at 0 first (hold_on_start)
    start_k = axis.k
    axis.goal(MoveGoal(target=target))
    while axis.result is None:
        axis.step()
    result = axis.result
    assert result.success and result.error_code == ERROR_NONE, result
    axis.run(0.5)  # the record goes on past the success, as a recording would

    moves = analyze(axis.run_data(), u_max=axis.params.u_max, b=axis.params.b)
    assert len(moves) == 1
    move = moves[0]
    assert move.start == pytest.approx(start_k * T, abs=1e-12)
    assert result.settling_time == move.settling_time  # the same samples, the same metric
    assert result.overshoot == move.overshoot
    assert result.peak_speed == max(abs(o.v_hat) for o in axis.outputs[start_k:])
    # the offline core loop from rest at 0 to the target: the same settling time
    trace = simulate(axis.params, DoubleIntegrator(b=1120.0, counts_per_rev=10_000), target, 1.0)
    offline = move_metrics(trace.t, trace.y_meas, target, y0=0.0).settling_time
    assert result.settling_time == pytest.approx(offline, abs=1e-12)
    # and the paper's neighbourhood (Fig. 9: 0.106 s for pi, 0.128 s for 2 pi, 0.172 s for 4 pi)
    assert 0.05 < result.settling_time < 0.25
    # it succeeded SETTLE_HOLD after entering the band for good (the last sample outside)
    success_k = start_k + round((result.settling_time + SETTLE_HOLD) / T)
    assert abs(len(axis.outputs) - round(0.5 / T) - 1 - success_k) <= 1


def test_feedback_every_period_of_sample_time_with_the_move_state() -> None:
    axis = Axis()
    axis.step()
    axis.goal(MoveGoal(target=2 * math.pi))
    while axis.result is None:
        axis.step()
    elapsed = np.array([f.elapsed for f in axis.feedback])
    assert elapsed[0] == 0.0
    assert np.allclose(np.diff(elapsed), FEEDBACK_PERIOD, atol=1e-9)  # 50 Hz >= 20 Hz
    last = axis.feedback[-1]
    assert last.error == pytest.approx(2 * math.pi - last.position, abs=1e-15)


def test_a_given_band_and_speed_limit() -> None:
    """settle_band [rad] as the band; v_max is the server's (the loop's parameters):
    with it set in the loop, the peak speed stays at v_max (speed regulation, (19)-(21))."""
    v_max = 60.0
    axis = Axis(PtosParams(v_max=v_max))
    axis.step()
    start_k = axis.k
    axis.goal(MoveGoal(target=8 * math.pi, settle_band=0.01, v_max=v_max))
    while axis.result is None:
        axis.step()
    assert axis.result.success
    move = analyze(axis.run_data(), band=0.01 / (8 * math.pi))[0]
    assert axis.result.settling_time == move.settling_time
    assert axis.result.peak_speed <= v_max * 1.05
    y = np.array([o.position for o in axis.outputs[start_k:]])
    assert abs(y[-1] - 8 * math.pi) <= 0.01


def test_timeout_aborts_with_what_was_measured() -> None:
    axis = Axis()
    axis.step()
    axis.goal(MoveGoal(target=4 * math.pi, timeout=0.05))
    while axis.result is None:
        axis.step()
    r = axis.result
    assert not r.success and r.error_code == ERROR_TIMEOUT and "0.05 s" in r.error_message
    assert math.isnan(r.settling_time)  # outside the band at the end
    assert axis.k * T == pytest.approx(0.002 + 0.05 + T, abs=1.5 * T)
    assert 0.0 < r.final_position < 4 * math.pi and r.peak_speed > 0.0


def test_a_fault_aborts_naming_it() -> None:
    axis = Axis()
    axis.step()
    axis.goal(MoveGoal(target=4 * math.pi))
    axis.run(0.02)
    axis.step(y=1000.0)  # an impossible jump latches
    assert axis.result is not None and axis.result.error_code == ERROR_FAULT
    assert FAULT_NAMES[FAULT_ENCODER_JUMP] in axis.result.error_message


def test_a_quick_stop_ends_the_goal_and_another_setpoint_preempts_it() -> None:
    axis = Axis()
    axis.step()
    axis.goal(MoveGoal(target=4 * math.pi))
    axis.run(0.02)
    axis.loop.quick_stop(axis.k * T)
    axis.step()
    assert axis.result is not None and axis.result.error_code == ERROR_NOT_ENABLED

    other = Axis()
    other.step()
    other.goal(MoveGoal(target=4 * math.pi))
    other.run(0.02)
    other.loop.setpoint(1.0, other.k * T)  # e.g. a set-point the node did not report
    other.step()
    assert other.result is not None and other.result.error_code == ERROR_PREEMPTED


def test_end_from_outside_and_a_goal_already_reached() -> None:
    axis = Axis()
    axis.step()
    tracker = axis.goal(MoveGoal(target=2.0))
    axis.run(0.03)
    ended = tracker.end(ERROR_PREEMPTED, "preempted by a new goal")
    assert not ended.success and ended.error_message == "preempted by a new goal"
    assert math.isnan(ended.settling_time) and ended.overshoot == 0.0
    assert tracker.sample(axis.outputs[-1], 1.0) is ended  # ended stays ended

    there = Axis()
    there.step()
    there.goal(MoveGoal(target=there.outputs[-1].position))
    there.step()
    assert there.result is not None and there.result.success and there.result.settling_time == 0.0


def test_goal_fields_validated_and_defaults() -> None:
    assert MoveGoal(target=1.0, v_max=math.nan).speed_limit is None
    assert MoveGoal(target=1.0, v_max=0.0).speed_limit is None
    assert MoveGoal(target=1.0, v_max=5.0).speed_limit == 5.0
    assert MoveGoal(target=1.0).time_limit == DEFAULT_TIMEOUT
    for bad in (dict(target=math.nan), dict(target=math.inf), dict(target=1.0, v_max=-1.0),
                dict(target=1.0, settle_band=-0.1), dict(target=1.0, timeout=math.nan)):
        with pytest.raises(ParameterError):
            MoveGoal(**bad)
