"""PtosController: the laws (11), (21), the work flow of Fig. 2, set-point changes, faults."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from ptos_servo.core.controller import PtosController, ptos_velocity_profile
from ptos_servo.core.modes import Mode
from ptos_servo.core.metrics import move_metrics
from ptos_servo.core.params import PtosParams
from ptos_servo.closedloop.simulate import simulate
from ptos_sim.double_integrator import DoubleIntegrator

MSG = Path(__file__).resolve().parent.parent / "msg_defs" / "msg" / "ControllerState.msg"
PI = math.pi


def _plant(**kwargs):
    plant = DoubleIntegrator(u_max=1.5, **kwargs)
    plant.reset()
    return plant


def _move(target, duration=1.0, d=0.0, b_plant=1120.0, **params):
    p = PtosParams(**params)
    trace = simulate(p, _plant(disturbance=d, b=b_plant), target, duration)
    return trace, move_metrics(trace.t, trace.y, target, y0=0.0, v=trace.v, u=trace.u, u_max=1.5, v_max=p.v_max)


def test_mode_values_match_controller_state_msg():
    from ptos_servo.drive.state import MODE_DISABLED, MODE_QUICK_STOP

    constants = dict(re.findall(r"uint8 MODE_(\w+)=(\d+)", MSG.read_text()))
    drive = {"QUICK_STOP": MODE_QUICK_STOP, "DISABLED": MODE_DISABLED}  # the drive's own modes
    assert {k: int(v) for k, v in constants.items()} == {m.name: m.value for m in Mode} | drive


@pytest.mark.parametrize("e", [0.3, -1.0, 1.2, 5.0, -40.0])
def test_ptos_law_from_rest(e):
    p = PtosParams()
    c = PtosController(p)
    c.reset(0.0)
    out = c.step(0.0, e)  # at rest, estimates zero: u = k2 f_p(e)
    expected = p.k2 * ptos_velocity_profile(e, p)
    assert out.u_unsaturated == pytest.approx(expected, rel=1e-12)
    assert out.u_applied == pytest.approx(max(-1.5, min(1.5, expected)), rel=1e-12)
    assert out.mode == (Mode.HOLD if abs(e) <= p.y_l else Mode.PTOS)
    assert out.e == e


def test_idle_until_first_step_and_reset():
    c = PtosController(PtosParams())
    assert c.mode == Mode.IDLE
    out = c.step(2.0, 2.0)  # the first step starts the observer at y
    assert out.mode == Mode.HOLD and out.u_applied == 0.0 and out.v_hat == 0.0
    c.reset(1.0)
    assert c.mode == Mode.IDLE


def test_nominal_move_passes_through_modes_and_settles():
    trace, m = _move(4 * PI)
    assert m.overshoot_percent <= 2.0
    assert m.steady_state_error <= 1e-9
    modes = [Mode(x) for x in trace.mode]
    assert modes[0] == Mode.PTOS and modes[-1] == Mode.HOLD
    assert Mode.SPEED_REGULATION not in modes


@pytest.mark.parametrize("d", [0.2, 0.8, -0.2, -0.8])
@pytest.mark.parametrize("target", [PI, 4 * PI])
def test_constant_disturbance_is_rejected_without_integrator(d, target):
    _, m = _move(target, duration=1.5, d=d)
    assert m.steady_state_error <= 1e-6
    assert not math.isnan(m.settling_time)


@pytest.mark.parametrize("v_max", [100.0, 150.0])
@pytest.mark.parametrize("d", [0.0, 0.2, -0.2])
def test_speed_limit_respected(v_max, d):
    trace, m = _move(16 * PI, duration=1.5, d=d, v_max=v_max)
    assert m.speed_excess_percent <= 2.0
    assert m.steady_state_error <= 1e-6
    sr = np.flatnonzero(trace.mode == Mode.SPEED_REGULATION)
    assert sr.size > 0
    # one contiguous stage; afterwards PTOS braking and HOLD, never speed regulation again
    assert np.all(np.diff(sr) == 1)
    p = PtosParams(v_max=v_max)
    assert abs(16 * PI - trace.y[sr[-1] + 1]) <= p.e_m
    # during the stage the speed is held at v_max (after its transient)
    assert np.abs(trace.v[sr[len(sr) // 2:]] - v_max).max() < 0.01 * v_max


def test_short_stroke_never_enters_speed_regulation():
    p = PtosParams(v_max=100.0)
    target = 0.9 * p.r_hat_m
    trace, m = _move(target, v_max=100.0)
    assert Mode.SPEED_REGULATION not in set(trace.mode.tolist())
    assert m.speed_excess_percent == 0.0


def test_farther_setpoint_mid_move_keeps_speed_regulation():
    p = PtosParams(v_max=100.0)
    trace = simulate(p, _plant(), lambda t: 8 * PI if t < 0.15 else 16 * PI, 1.2)
    m = move_metrics(trace.t, trace.y, 16 * PI, y0=0.0, v=trace.v, v_max=100.0)
    k = int(round(0.15 / p.T))
    assert trace.mode[k - 1] == Mode.SPEED_REGULATION and trace.mode[k] == Mode.SPEED_REGULATION
    assert m.speed_excess_percent <= 2.0 and m.overshoot_percent <= 2.0
    assert m.steady_state_error <= 1e-6


def test_nearer_setpoint_mid_move_hands_over_to_ptos():
    p = PtosParams(v_max=100.0)
    switch = 0.2  # in speed regulation, about 15 rad from the start
    trace = simulate(p, _plant(), lambda t: 16 * PI if t < switch else 20.0, 1.0)
    k = int(round(switch / p.T))
    assert trace.mode[k - 1] == Mode.SPEED_REGULATION
    assert abs(20.0 - trace.y[k]) <= p.e_m
    assert trace.mode[k] == Mode.PTOS and trace.u[k] == -1.5  # brakes at once
    assert Mode.SPEED_REGULATION not in set(trace.mode[k:].tolist())
    assert abs(trace.y[-1] - 20.0) <= 1e-6


def test_reversal_during_speed_regulation():
    p = PtosParams(v_max=100.0)
    switch = 0.15
    trace = simulate(p, _plant(), lambda t: 16 * PI if t < switch else -8 * PI, 1.5)
    k = int(round(switch / p.T))
    assert trace.mode[k - 1] == Mode.SPEED_REGULATION and trace.v[k] > 95.0
    # PTOS brakes at -u_max at once, reverses, regulates -v_max, then settles
    assert trace.mode[k] == Mode.PTOS and trace.u[k] == -1.5
    later = trace.mode[k:]
    sr_neg = np.flatnonzero(later == Mode.SPEED_REGULATION)
    assert sr_neg.size > 0 and np.all(trace.v[k + sr_neg] < 0.0)
    assert np.abs(trace.v).max() <= 1.02 * 100.0
    assert abs(trace.y[-1] + 8 * PI) <= 1e-6 and trace.mode[-1] == Mode.HOLD


def test_set_params_mid_move_is_continuous():
    p = PtosParams()
    c = PtosController(p)
    plant = _plant()
    c.reset(0.0)
    u = 0.0
    for _ in range(40):
        u = c.step(plant.encoder_position(), 16 * PI).u_applied
        plant.advance(u, p.T)
    v_before = c.observer.v_hat
    c.set_params(p.replace(v_max=60.0, b=1000.0))
    out = c.step(plant.encoder_position(), 16 * PI)
    # estimates carried over: one sample of change, no reset to zero
    assert abs(out.v_hat - v_before) < 5.0 and c.params.v_max == 60.0
    assert out.mode == Mode.SPEED_REGULATION and out.u_applied == -1.5  # brakes to the new limit
    c.set_params(c.params.replace(v_max=math.inf))
    assert c.step(plant.encoder_position(), 16 * PI).mode == Mode.PTOS


def test_fault_outputs_zero_and_keeps_observer_fed():
    p = PtosParams()
    c = PtosController(p)
    plant = _plant(disturbance=0.1)
    c.reset(0.0)
    for _ in range(100):
        plant.advance(c.step(plant.encoder_position(), 2 * PI).u_applied, p.T)
    # encoder lost for 10 samples (y None), then back with 10 more fault samples
    for k in range(20):
        out = c.step_fault(None if k < 10 else plant.encoder_position())
        assert out.mode == Mode.FAULT and out.u_applied == 0.0 and out.u_unsaturated == 0.0
        plant.advance(out.u_applied, p.T)
    # the observer followed the 0 A coasting (with d = 0.1 A acting)
    assert c.observer.v_hat == pytest.approx(plant.speed, abs=0.5)
    for _ in range(500):
        plant.advance(c.step(plant.encoder_position(), 2 * PI).u_applied, p.T)
    assert abs(plant.position - 2 * PI) <= 1e-6


@pytest.mark.parametrize("b_ctrl", [840.0, 1400.0])
@pytest.mark.parametrize(
    "target, d",
    # no load; Fig. 14's load T_L = 0.1 N m (d = -0.1 / 0.712 A); Fig. 8's d = 0.2 A at pi
    [(PI, 0.0), (4 * PI, 0.0), (PI, -0.1 / 0.712), (4 * PI, -0.1 / 0.712), (PI, 0.2)],
)
def test_robust_to_b_error(b_ctrl, target, d):
    _, nominal = _move(target, d=d)
    _, m = _move(target, duration=1.5, d=d, b=b_ctrl)
    assert not math.isnan(m.settling_time)
    assert m.overshoot_percent <= 6.0
    assert m.settling_time <= 2.0 * nominal.settling_time
    assert m.steady_state_error <= 1e-6


@pytest.mark.parametrize("target", [PI, 4 * PI])
def test_paper_observer_variant_settles_slower(target):
    _, zoh = _move(target)
    _, paper = _move(target, observer="paper")
    assert paper.overshoot_percent <= 2.0 and paper.steady_state_error <= 1e-6
    assert paper.settling_time > 1.3 * zoh.settling_time
