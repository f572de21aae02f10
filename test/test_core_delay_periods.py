"""Input delays of whole sample periods and more (a synchronous fieldbus: the command acts at
the next SYNC, T after its sample; a late one 2 T): the exact delayed ZOH model, the commands
in flight, the observer exact on an exactly delayed double integrator, the predictor making
the loop the undelayed one shifted by m T, the design's loop and margins."""

import math

import numpy as np
import pytest

from ptos_servo.core.controller import PtosController
from ptos_servo.core.design import delay_margin, linear_loop, step_responses
from ptos_servo.core.metrics import overshoot_percent, settling_time
from ptos_servo.core.observer import ExtendedStateObserver, SampleTiming, input_motion
from ptos_servo.core.sampled import delay_split, delayed_zoh_model, flight_gains
from ptos_servo.core.params import PtosParams
from ptos_servo.closedloop.simulate import simulate
from ptos_servo.drive.loop import ControlLoop
from ptos_servo.errors import ParameterError
from ptos_servo.supervision import FAULT_NONE, SupervisionParams
from ptos_sim.delayed import DelayedCommand
from ptos_sim.double_integrator import DoubleIntegrator

P = PtosParams()
T = P.T
DELAYS = [T, 1.5 * T, 2 * T]  # the bus's delays: whole periods and a fraction beyond one


def test_delay_split():
    assert delay_split(T, 0.0007) == (0, 0.0007)  # below T: the fraction exactly
    assert delay_split(T, T) == (1, 0.0)
    assert delay_split(T, 2 * T) == (2, 0.0)
    m, f = delay_split(T, 1.5 * T)
    assert m == 1 and f == pytest.approx(0.5 * T, rel=1e-12)
    assert delay_split(T, 3 * 0.002 / 3) == (1, 0.0)  # a rounding distance from T is T


@pytest.mark.parametrize("tau", DELAYS)
def test_delayed_model_is_the_exact_delayed_plant(tau):
    # x[k+1] = A x[k] + B0 u[k-m] + B1 u[k-m-1] against the plant integrated piecewise
    b = 1120.0
    m, f = delay_split(T, tau)
    model = delayed_zoh_model(b, T, 110.0, tau)
    assert model.whole == m
    plant = DoubleIntegrator(b=b, disturbance=0.2)
    plant.reset(position=0.3, speed=4.0)
    u_old, u_new = 0.7, -1.1  # u[k-m-1], u[k-m]
    plant.advance(u_old, f)
    plant.advance(u_new, T - f)
    expected = model.A @ np.array([0.3, 4.0, 0.2]) + model.B0 * u_new + model.B1 * u_old
    np.testing.assert_allclose([plant.position, plant.speed], expected[:2], rtol=1e-13)


def test_flight_gains_closed_form():
    b = 1000.0
    c_y, c_v = flight_gains(b, T, T)  # m = 1, f = 0: u[k-1] acts over the whole next period
    np.testing.assert_allclose(c_y, [b * T * T / 2, 0.0], rtol=1e-14, atol=0.0)
    np.testing.assert_allclose(c_v, [b * T, 0.0], rtol=1e-14, atol=0.0)
    f = 0.5 * T  # m = 1: u[k-2] for f, then u[k-1] for T - f
    c_y, c_v = flight_gains(b, T, T + f)
    h = T - f
    np.testing.assert_allclose(c_y, [b * h * h / 2, b * f * f / 2 + b * f * h], rtol=1e-12)
    np.testing.assert_allclose(c_v, [b * h, b * f], rtol=1e-12)
    assert flight_gains(b, T, 0.0007) == ((), ())
    # the closed form is the motion of input_motion on the commands as they act
    for tau in (T, 1.3 * T, 2 * T):
        c_y, c_v = flight_gains(b, T, tau)
        m, f = delay_split(T, tau)
        flight = (0.3, -1.1, 0.7)[:m + 1]  # u[k-1], u[k-2], ...
        timing = SampleTiming(m * T, ((0.0, flight[m]),
                                      *((f + i * T, flight[m - 1 - i]) for i in range(m))))
        y, v, _ = input_motion(b, timing)
        assert y == pytest.approx(sum(c * u for c, u in zip(c_y, flight)), rel=1e-12)
        assert v == pytest.approx(sum(c * u for c, u in zip(c_v, flight)), rel=1e-12)


def test_delayed_command_plant_acts_late():
    plant = DelayedCommand(DoubleIntegrator(b=1.0), 1.5 * T)
    plant.reset()
    plant.advance(2.0, T)  # acts from 1.5 T
    assert plant.speed == 0.0 and plant.acting == 0.0
    plant.advance(0.0, T)  # 2.0 for 0.5 T, then 0 A from 2.5 T
    assert plant.speed == pytest.approx(2.0 * 0.5 * T, rel=1e-12)
    assert plant.acting == 2.0
    plant.advance(0.0, T)
    assert plant.speed == pytest.approx(2.0 * T, rel=1e-12) and plant.acting == 0.0


@pytest.mark.parametrize("tau", DELAYS)
def test_observer_is_exact_on_the_exactly_delayed_plant(tau):
    # arbitrary commands and a constant load: after the observer's transient (|z|^k, here
    # e^-0.156 k) its estimates are those of the plant to rounding
    rng = np.random.default_rng(21)
    params = P.replace(input_delay=tau)
    plant = DelayedCommand(DoubleIntegrator(b=P.b, disturbance=0.3), tau)
    plant.reset()
    obs = ExtendedStateObserver(params, 0.0)
    u_prev = 0.0
    errors = []
    for _ in range(600):
        obs.update(plant.encoder_position(), u_prev)
        errors.append((obs.v_hat - plant.speed, obs.d_hat - plant.disturbance))
        u = float(rng.uniform(-1.5, 1.5))
        plant.advance(u, T)
        u_prev = u
    errors = np.abs(np.array(errors[400:]))
    assert errors[:, 0].max() < 1e-9 and errors[:, 1].max() < 1e-11  # rad/s, A
    # the undelayed observer on the same plant: biased by the commands it misplaces
    plain = ExtendedStateObserver(P, 0.0)
    plant.reset()
    u_prev, worst = 0.0, 0.0
    for k in range(600):
        plain.update(plant.encoder_position(), u_prev)
        if k >= 400:
            worst = max(worst, abs(plain.v_hat - plant.speed))
        u = float(rng.uniform(-1.5, 1.5))
        plant.advance(u, T)
        u_prev = u
    assert worst > 1.0  # rad/s


def _move(params, tau, target=2 * math.pi, duration=0.5, load=0.0):
    plant = DelayedCommand(DoubleIntegrator(b=params.b, u_max=params.u_max, disturbance=load), tau)
    plant.reset()
    return simulate(params, plant, target, duration)


@pytest.mark.parametrize("m", [1, 2])
def test_whole_period_delay_is_the_undelayed_loop_shifted(m):
    # the observer exact and the predictor exact: y(t + m T) of the delayed loop is y(t) of the
    # undelayed one, and the move settles exactly m T later (to rounding)
    tau = m * T
    base = _move(P, 0.0)
    delayed = _move(P.replace(input_delay=tau), tau)
    np.testing.assert_allclose(delayed.y[m:], base.y[:-m], atol=1e-9)
    np.testing.assert_allclose(delayed.u, base.u, atol=1e-9)  # the same commands, m T later
    t_base = settling_time(base.t, base.y, 2 * math.pi, 0.0)
    t_delayed = settling_time(delayed.t, delayed.y, 2 * math.pi, 0.0)
    assert t_delayed == pytest.approx(t_base + tau, abs=1e-9)


@pytest.mark.parametrize("tau", DELAYS)
@pytest.mark.parametrize("load", [0.0, 0.4])
def test_delayed_move_settles_like_the_undelayed(tau, load):
    # stated tolerance: within the delay itself (+ 2 % of the undelayed settling under a load,
    # whose estimate the observer learns during the move), overshoot <= 2 %
    target = 2 * math.pi
    base = _move(P, 0.0, load=load)
    aware = _move(P.replace(input_delay=tau), tau, load=load)
    t_base = settling_time(base.t, base.y, target, 0.0)
    t_aware = settling_time(aware.t, aware.y, target, 0.0)
    assert abs(t_aware - t_base) <= tau + (0.02 * t_base if load else 1e-9)
    assert overshoot_percent(aware.t, aware.y, target, 0.0) <= 2.0


def _brute_force(params, b_ratio, tau, steps, step=0.5):
    plant = DelayedCommand(DoubleIntegrator(b=b_ratio * params.b), tau)
    plant.reset()
    trace = simulate(params, plant, step, steps * params.T)
    assert np.all(np.abs(trace.u_unsat) < params.u_max)
    return trace.y


@pytest.mark.parametrize("b_ratio, tau, modelled", [(1.0, T, T), (1.1, 1.5 * T, T), (1.0, 2 * T, 2 * T),
                                                     (0.9, 0.0, T), (1.0, 1.25 * T, 1.5 * T)])
def test_design_loop_matches_the_controller_with_its_predictor(b_ratio, tau, modelled):
    params = P.replace(input_delay=modelled)
    expected = _brute_force(params, b_ratio, tau, 200)
    y = step_responses([linear_loop(params, b_ratio, tau)], 0.5, 200)[0]
    np.testing.assert_allclose(y, expected, atol=1e-11)


@pytest.mark.parametrize("m", [1, 2])
def test_design_whole_period_delay_keeps_the_undelayed_poles_and_margin(m):
    params = P.replace(input_delay=m * T)
    undelayed = linear_loop(P).poles(tol=1e-6)
    got = linear_loop(params, 1.0, m * T).poles(tol=1e-6)  # the shift register's zeros dropped
    assert got.size == undelayed.size
    for z in undelayed:
        assert np.min(np.abs(got - z)) < 1e-6
    # the margin beyond the modelled delay: within one period of the undelayed loop's
    assert abs(delay_margin(params) - delay_margin(P)) < T
    assert delay_margin(params, below=True) == math.inf  # stable down to no delay


@pytest.mark.parametrize("tau", [0.0, T, 2 * T])
def test_quantization_margin_is_the_controllers_impulse_response(tau):
    # Delta_q = (q/2) sum |h|, h the true speed's response to a unit encoder impulse in the
    # speed loop (21): against the controller itself, cruising at v_m on the delayed plant,
    # a small impulse eps in one reading (the loop is linear there)
    q, eps, k0 = 2 * math.pi / 10000, 1e-5, 400
    params = P.replace(v_max=50.0, encoder_resolution=q, input_delay=tau)

    def speeds(impulse):
        plant = DelayedCommand(DoubleIntegrator(b=P.b), tau)
        plant.reset()
        ctrl = PtosController(params)
        ctrl.reset(0.0)
        out = []
        for k in range(k0 + 1200):
            y = plant.position - (impulse if k == k0 else 0.0)
            step = ctrl.step(y, 1e4)
            assert k < 100 or step.mode == 2  # speed regulation, unsaturated
            plant.advance(step.u_applied, T)
            out.append(plant.speed)
        return np.array(out)

    h = (speeds(eps) - speeds(0.0))[k0:] / eps
    assert 0.5 * q * np.abs(h).sum() == pytest.approx(params.quantization_margin, rel=1e-5)


def test_drive_loop_on_the_delayed_plant_follows_without_fault():
    # the drive loop (following-error model driven by the commands as they act) on a plant a
    # period late: no fault, the move done
    params = P.replace(input_delay=T)
    loop = ControlLoop(params, SupervisionParams(), 0.0)
    plant = DelayedCommand(DoubleIntegrator(b=P.b, u_max=P.u_max), T)
    plant.reset()
    loop.on_sample(plant.encoder_position(), 0.0, 0.0)
    loop.setpoint(2 * math.pi, 0.0)
    worst = 0.0
    for k in range(1, 300):
        out = loop.on_sample(plant.encoder_position(), k * T, k * T)
        assert out.fault_bits == FAULT_NONE
        worst = max(worst, abs(loop.following_error))
        plant.advance(out.u_applied, T)
    assert abs(plant.position - 2 * math.pi) < 1e-3
    assert worst < 0.01  # rad: the model moves with the plant


class LaggedDoubleIntegrator:
    """y' = v, v' = b (i + d), i' = (u - i)/tau: exact over any interval with u held."""

    def __init__(self, b: float, tau: float, d: float = 0.0) -> None:
        self.b, self.tau, self.d = b, tau, d
        self.time = self.position = self.speed = self.current = 0.0

    def reset(self, position=0.0, speed=0.0) -> None:
        self.time, self.position, self.speed, self.current = 0.0, position, speed, 0.0

    @property
    def disturbance(self) -> float:
        return self.d

    def encoder_position(self) -> float:
        return self.position

    def advance(self, u: float, h: float) -> None:
        b, tau, q = self.b, self.tau, self.current - u
        a = math.exp(-h / tau)
        self.position += self.speed * h + b * (u + self.d) * h * h / 2 + b * q * tau * (h - tau * (1 - a))
        self.speed += b * (u + self.d) * h + b * q * tau * (1 - a)
        self.current = u + q * a
        self.time += h


def run_unlagged_prediction(params, m, tau_i, target):
    """The lag loop over the delay with the controller's predictor told no lag (tau_i = 0
    in the controller, the plant lagged)."""
    plant = DelayedCommand(LaggedDoubleIntegrator(P.b, tau_i), m * T)
    plant.reset()
    return simulate(params.replace(tau_i=0.0, input_delay=m * T), plant, target, 0.5)


@pytest.mark.parametrize("m", [1, 2])
def test_current_lag_with_whole_period_delay_is_the_lag_loop_shifted(m):
    # the drive model tau_i over a bus: on a plant that is exactly the lag, delayed m T, the
    # observer with the lag model and the predictor through the lag make the loop the
    # undelayed lag loop shifted by m T (the same commands; y to 1e-9)
    tau_i, target = 0.0015, 2 * math.pi
    params = P.replace(tau_i=tau_i, v_max=100.0)

    def run(delay):
        plant = DelayedCommand(LaggedDoubleIntegrator(P.b, tau_i), delay)
        plant.reset()
        return simulate(params.replace(input_delay=delay), plant, target, 0.5)

    base, delayed = run(0.0), run(m * T)
    np.testing.assert_allclose(delayed.y[m:], base.y[:-m], atol=1e-9)
    np.testing.assert_allclose(delayed.u, base.u, atol=1e-9)
    np.testing.assert_allclose(delayed.v_hat, delayed.v, atol=1e-9)  # the observer exact
    # the same without the predictor's lag (the lag-free flight motion): not the shifted loop
    assert np.abs(run_unlagged_prediction(params, m, tau_i, target).y[m:] - base.y[:-m]).max() > 1e-4


def test_parameters_refuse_what_a_long_delay_does_not_model():
    with pytest.raises(ParameterError, match="nominal"):
        PtosParams(input_delay=T, sample_timing="measured")
    with pytest.raises(ParameterError, match="kappa_i"):
        PtosParams(input_delay=T, kappa_i=1e-4)
    with pytest.raises(ParameterError, match="tau_i"):
        PtosParams(input_delay=1.5 * T, tau_i=0.0015)  # the lag over a split sample
    PtosParams(input_delay=T, tau_i=0.0015)  # whole periods: the lag model shifted
    PtosController(PtosParams(input_delay=2 * T))  # the longest
