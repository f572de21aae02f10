"""The cascade baseline: trapezoid profile vs closed forms, cascade tracking, parameters, and the
comparison with PTOS (ptos offline compare) on both plants."""

import math

import numpy as np
import pytest

from ptos_servo.closedloop.experiments import PlantSetup, compare_rows, matched_cascade
from ptos_servo.core.params import PtosParams
from ptos_servo.core.baseline import CascadeController, CascadeParams
from ptos_servo.core.modes import Mode
from ptos_servo.core.metrics import move_metrics
from ptos_servo.closedloop.simulate import simulate
from ptos_servo.core.trapezoid import TrapezoidProfile
from ptos_servo.errors import ParameterError
from ptos_sim.double_integrator import DoubleIntegrator

PI = math.pi
A = 0.95 * 1120.0 * 1.5  # the default profile acceleration alpha b u_max [rad/s^2]


def _samples(profile, n=20001):
    t = np.linspace(0.0, profile.duration, n)
    s = [profile.at(x) for x in t]
    return t, np.array([p.position for p in s]), np.array([p.speed for p in s]), np.array([p.acceleration for p in s])


@pytest.mark.parametrize("theta", [0.5, PI, 8 * PI])
def test_triangle_against_closed_form(theta):
    p = TrapezoidProfile.plan(0.0, theta, A)
    assert p.duration == pytest.approx(2.0 * math.sqrt(theta / A), rel=1e-12)
    assert p.v_r == pytest.approx(math.sqrt(A * theta), rel=1e-12)
    assert p.t_v == 0.0
    t, x, v, _ = _samples(p)
    assert x[-1] == theta and v[-1] == 0.0
    # position is the integral of speed (trapezoidal rule, error O(dt^2))
    assert np.trapezoid(v, t) == pytest.approx(theta, rel=1e-7)
    assert np.max(np.abs(np.diff(x))) < 1.01 * p.v_r * (t[1] - t[0])  # continuous


@pytest.mark.parametrize("theta, v_max", [(8 * PI, 100.0), (16 * PI, 150.0), (-4 * PI, 50.0)])
def test_trapezoid_against_closed_form(theta, v_max):
    p = TrapezoidProfile.plan(1.0, 1.0 + theta, A, v_max)
    assert p.duration == pytest.approx(abs(theta) / v_max + v_max / A, rel=1e-12)
    assert p.v_r == math.copysign(v_max, theta) and p.t_a == pytest.approx(v_max / A, rel=1e-12)
    t, x, v, a = _samples(p)
    assert x[-1] == 1.0 + theta and np.max(np.abs(v)) == pytest.approx(v_max, rel=1e-12)
    assert np.max(np.abs(a)) == A
    assert 1.0 + np.trapezoid(v, t) == pytest.approx(1.0 + theta, rel=1e-7)
    assert p.cruising(p.t_a + 0.5 * p.t_v) and not p.cruising(0.5 * p.t_a)


@pytest.mark.parametrize("v0, x1", [(150.0, 30.0), (150.0, 2.0), (-80.0, 10.0), (150.0, 0.0)])
def test_replan_from_moving_ends_at_rest_on_target(v0, x1):
    # a new target mid-move: starts at (x0, v0), ends at x1 at rest, speed continuous, |a| <= a_max
    p = TrapezoidProfile.plan(5.0, x1, A, 200.0, v0)
    t, x, v, a = _samples(p)
    assert v[0] == v0 and x[-1] == x1 and v[-1] == 0.0
    assert np.max(np.abs(np.diff(v))) <= A * (t[1] - t[0]) * (1 + 1e-9)
    assert 5.0 + np.trapezoid(v, t) == pytest.approx(x1, abs=1e-5)


def test_profile_rejects_invalid():
    with pytest.raises(ParameterError, match="a_max"):
        TrapezoidProfile.plan(0.0, 1.0, 0.0)
    with pytest.raises(ParameterError, match="v_max"):
        TrapezoidProfile.plan(0.0, 1.0, A, -1.0)
    with pytest.raises(ParameterError, match="x1"):
        TrapezoidProfile.plan(0.0, math.nan, A)


@pytest.mark.parametrize(
    "changes, name",
    [
        ({"k_pos": 0.0}, "k_pos"), ({"k_vel": math.nan}, "k_vel"), ({"T_i": 0.0}, "T_i"),
        ({"a_max": 1.01 * 1120 * 1.5}, "a_max"), ({"v_max": -1.0}, "v_max"), ({"u_max": math.inf}, "u_max"),
        ({"k_vel": 0.5}, "k_vel"), ({"k_pos": 400.0}, "k_pos"), ({"feedforward": 1}, "feedforward"),
        ({"b": "1120"}, "b"),
    ],
)
def test_invalid_params_raise(changes, name):
    with pytest.raises(ParameterError, match=name):
        CascadeParams(**changes)


def test_tuning_rule():
    p = CascadeParams.tuned(110.0)
    assert p == CascadeParams()
    assert p.omega_c == pytest.approx(110.0) and p.k_pos == 27.5 and p.T_i == pytest.approx(4 / 110)
    assert p.a_max == pytest.approx(0.95 * 1120 * 1.5) and math.isinf(p.omega_f)
    with pytest.raises(ParameterError, match="omega_c"):
        CascadeParams.tuned(0.0)


def _move(params, target, d=0.0, b_plant=1120.0, duration=1.0):
    plant = DoubleIntegrator(b=b_plant, disturbance=d, u_max=1.5)
    plant.reset()
    trace = simulate(params, plant, target, duration)
    return trace, move_metrics(trace.t, trace.y, target, y0=0.0, v=trace.v, u=trace.u, u_max=1.5)


@pytest.mark.parametrize("m", [1, 2, 4, 8])
def test_cascade_tracks_without_overshoot(m):
    trace, metrics = _move(CascadeParams(), m * PI)
    assert metrics.overshoot_percent <= 0.05 and metrics.steady_state_error <= 1e-8
    # nominal model: feed-forward alone follows the profile, so the axis enters the band when
    # the profile does: duration - sqrt(2 * 0.02 theta / a_max) (braking from the band edge)
    profile = TrapezoidProfile.plan(0.0, m * PI, A)
    ref = np.array([profile.at(t).position for t in trace.t])
    # exact but for the sample holding the accelerate/brake switch (mean acceleration held)
    assert np.max(np.abs(ref - trace.y)) <= 0.5 * A * 0.002**2
    band_entry = profile.duration - math.sqrt(2 * 0.02 * m * PI / A)
    assert metrics.settling_time == pytest.approx(band_entry, abs=1e-4)
    assert set(np.unique(trace.mode)) == {Mode.PTOS, Mode.HOLD}


@pytest.mark.parametrize("d", [0.2, -0.2, -0.8])
def test_integrator_removes_constant_disturbance(d):
    trace, metrics = _move(CascadeParams(), 2 * PI, d=d)
    assert metrics.steady_state_error <= 1e-6
    assert trace.d_hat[-1] == pytest.approx(d, abs=1e-6)  # d_hat = -I
    # without the integrator the closed form of the P/P loops: e = -d / (k_vel k_pos)
    p = CascadeParams(T_i=math.inf)
    trace, _ = _move(p, 2 * PI, d=d)
    assert (trace.r - trace.y)[-1] == pytest.approx(-d / (p.k_vel * p.k_pos), rel=1e-4)


def test_speed_limited_profile_and_modes():
    trace, metrics = _move(CascadeParams(v_max=100.0), 8 * PI)
    assert metrics.peak_speed <= 100.0 * 1.01 and metrics.overshoot_percent <= 0.5
    assert Mode.SPEED_REGULATION in set(trace.mode)


def test_setpoint_change_mid_move_is_smooth():
    plant = DoubleIntegrator(u_max=1.5)
    plant.reset()
    trace = simulate(CascadeParams(), plant, lambda t: 8 * PI if t < 0.1 else 2 * PI, 1.0)
    assert abs(trace.y[-1] - 2 * PI) <= 1e-6
    # the reference brakes at a_max from (x, v) = (a 0.1^2 / 2, a 0.1) and turns at x + v^2 / (2 a)
    assert np.max(trace.y) == pytest.approx(A * 0.1**2, abs=0.01)
    assert np.max(np.abs(np.diff(trace.v))) <= 1120 * 1.5 * 0.002 * (1 + 1e-9)


def test_simulate_takes_any_controller():
    c = CascadeController(CascadeParams())
    plant = DoubleIntegrator(u_max=1.5)
    plant.reset(1.0)
    c.reset(1.0)
    trace = simulate(CascadeParams(), plant, 1.0 + PI, 0.4, controller=c)
    assert trace.mode[0] == Mode.PTOS and abs(trace.y[-1] - 1.0 - PI) <= 1e-5


def _compare(ptos: PtosParams = PtosParams(), plant: PlantSetup = PlantSetup(),
             cascade_alpha: float | None = None) -> list[dict]:
    rows = compare_rows(ptos, matched_cascade(ptos, alpha=cascade_alpha), plant)
    return [r.as_dict() for r in rows]


def test_compare_double_integrator():
    """Measured: with the exact model the feed-forward cascade settles faster than PTOS (ratio
    0.77-0.96, loaded 0.81-0.90); with the controllers' b 25 % high it overshoots 7-22 % where
    PTOS stays <= 3.4 %; with an aiding d = +0.2 A it overshoots 4.4-5.1 %, PTOS <= 1.2 %."""
    rows = _compare()
    assert [round(r["target"] / PI) for r in rows] == [1, 2, 4, 8] * 2
    for r in rows:
        assert r["limit"] < r["cascade_settling_time"] and r["limit"] < r["ptos_settling_time"]
        assert r["ratio_cascade_ptos"] < 0.99
        assert r["cascade_overshoot_percent"] <= 2.0 and r["ptos_overshoot_percent"] <= 1.3
        assert r["cascade_steady_state_error"] <= 1e-5 and r["ptos_steady_state_error"] <= 1e-6
    for r in _compare(PtosParams(b=1400))[:4] + _compare(plant=PlantSetup(disturbance=0.2))[:4]:
        assert r["cascade_overshoot_percent"] >= 3.5
        assert r["cascade_overshoot_percent"] >= 1.5 * r["ptos_overshoot_percent"]
        assert r["ratio_cascade_ptos"] > 1.1


def test_compare_pmsm_same_alpha():
    """Measured on the PMSM (i_q lags its reference while the rotor accelerates), the cascade at
    a_max = alpha b u_max overshoots 4.5-16 % and settles 1.17-1.52x slower than PTOS on 2pi-8pi
    (pi: 1.22x, loaded 0.80x); derated to alpha = 0.8 it is on par (0.81-1.01x), overshoot
    <= 1.95 %."""
    rows = _compare(plant=PlantSetup(kind="pmsm"))
    for r in rows:
        assert r["ptos_overshoot_percent"] <= 1.0
        if r["target"] > 1.5 * PI:
            assert r["cascade_overshoot_percent"] >= 3.0 and r["ratio_cascade_ptos"] >= 1.1
    derated = _compare(plant=PlantSetup(kind="pmsm"), cascade_alpha=0.8)
    for r in derated:
        assert r["cascade_overshoot_percent"] <= 2.5 and 0.7 <= r["ratio_cascade_ptos"] <= 1.1
