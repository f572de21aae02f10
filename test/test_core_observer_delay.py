"""Delay-aware observer (input_delay): tau = 0 is the plain ZOH observer to the bit; on a
plant whose command acts tau late it is unbiased where the plain one has the closed-form
bias, and a 2pi move settles closer to the undelayed one."""

import math

import numpy as np
import pytest

from ptos_servo.core.controller import PtosController
from ptos_servo.core.metrics import settling_time
from ptos_servo.core.observer import ExtendedStateObserver, delayed_observer_matrices
from ptos_servo.core.sampled import butterworth_poles, delayed_zoh_model
from ptos_servo.core.params import PtosParams
from ptos_servo.errors import ParameterError
from ptos_sim.double_integrator import DoubleIntegrator

P = PtosParams()
TAU = 0.0007  # s, the median command latency measured in realtime on this machine (#13)


def test_zero_delay_is_the_plain_zoh_observer_bit_for_bit():
    b, T = P.b, P.T
    model = delayed_zoh_model(b, T, P.omega_o, 0.0)
    assert np.all(model.B1 == 0.0)
    f, g0, g1, h = delayed_observer_matrices(P)
    assert np.all(g1 == 0.0)
    # the equations sheet's ZOH observer: F = A22 - L A12, G = B2 - L bT^2/2, H = L
    a12 = np.array([T, b * T * T / 2.0])
    a22 = np.array([[1.0, b * T], [0.0, 1.0]])
    assert np.array_equal(f, a22 - np.outer(h, a12))
    assert np.array_equal(g0, np.array([b * T, 0.0]) - h * (b * T * T / 2.0))
    assert PtosController(P)._bT_s == b * T  # the prediction horizon, kappa_i = 0


def test_delayed_model_is_the_exact_split_sample():
    b, T = 1120.0, 0.002
    m = delayed_zoh_model(b, T, 110.0, TAU)
    plant = DoubleIntegrator(b=b, disturbance=0.2)
    plant.reset(position=0.3, speed=4.0)
    x = np.array([0.3, 4.0, 0.2])
    u_prev, u = 0.7, -1.1
    plant.advance(u_prev, TAU)
    plant.advance(u, T - TAU)
    expected = m.A @ x + m.B0 * u + m.B1 * u_prev
    np.testing.assert_allclose([plant.position, plant.speed], expected[:2], rtol=1e-13)
    np.testing.assert_allclose(m.B0 + m.B1, [b * T * T / 2, b * T, 0.0], rtol=1e-13)


def test_delay_keeps_the_observer_poles():
    f, _, _, _ = delayed_observer_matrices(P.replace(input_delay=TAU))
    expected = np.exp(np.array(butterworth_poles(P.omega_o)) * P.T)
    np.testing.assert_allclose(sorted(np.linalg.eigvals(f), key=lambda z: z.imag),
                               sorted(expected, key=lambda z: z.imag), atol=1e-12)


def test_input_delay_range():
    assert PtosParams(input_delay=0.004).input_delay == 0.004  # 2 T, the longest
    with pytest.raises(ParameterError, match="input_delay"):
        PtosParams(input_delay=0.0041)
    with pytest.raises(ParameterError, match="input_delay"):
        PtosParams(input_delay=-1e-4)
    with pytest.raises(ParameterError, match="zoh"):
        PtosParams(input_delay=1e-4, observer="paper")


def _ramp_errors(params, tau, n=400, c=20.0):
    """Observer errors (v_hat - v, d_hat - d) on the delayed plant with u_k = c k T [A]."""
    plant = DoubleIntegrator(b=params.b)
    plant.reset()
    obs = ExtendedStateObserver(params, 0.0)
    u_prev = 0.0
    for k in range(n):
        obs.update(plant.encoder_position(), u_prev)
        err = (obs.v_hat - plant.speed, obs.d_hat - plant.disturbance)
        u = c * k * params.T
        plant.advance(u_prev, tau)
        plant.advance(u, params.T - tau)
        u_prev = u
    return np.array(err)


def test_ramp_bias_closed_form_and_none_when_delay_aware():
    # a command ramp u_k = c k T: the plain observer sees the input short of its model by
    # eps_y = -B1_y c T (position), eps_w = [-b tau c T, 0] (speed) every sample, so its
    # error settles at (I - F)^-1 (L eps_y - eps_w)
    c, tau = 20.0, TAU
    f, _, _, h = delayed_observer_matrices(P)
    m = delayed_zoh_model(P.b, P.T, P.omega_o, tau)
    eps_y = -m.B1[0] * c * P.T
    eps_w = np.array([-m.B1[1] * c * P.T, 0.0])
    bias = np.linalg.solve(np.eye(2) - f, h * eps_y - eps_w)
    plain = _ramp_errors(P, tau, c=c)
    np.testing.assert_allclose(plain, bias, rtol=1e-6)
    assert plain[1] == pytest.approx(-c * tau, rel=1e-6)  # d_hat short by c tau [A]
    aware = _ramp_errors(P.replace(input_delay=tau), tau, c=c)
    assert np.all(np.abs(aware) < 1e-9 * np.abs(bias))


def _move(params, tau, target=2 * math.pi, duration=0.5):
    plant = DoubleIntegrator(b=params.b, u_max=params.u_max)
    plant.reset()
    ctrl = PtosController(params)
    ctrl.reset(0.0)
    n = int(round(duration / params.T))
    t, y, u_prev = np.arange(n) * params.T, np.empty(n), 0.0
    for k in range(n):
        y[k] = plant.position
        u = ctrl.step(plant.encoder_position(), target).u_applied
        plant.advance(u_prev, tau)
        plant.advance(u, params.T - tau)
        u_prev = u
    return settling_time(t, y, target, 0.0)


@pytest.mark.parametrize("tau", [TAU, 0.0012])
def test_delayed_2pi_move_settles_closer_to_the_undelayed(tau):
    undelayed = _move(P, 0.0)
    plain = _move(P, tau)
    aware = _move(P.replace(input_delay=tau), tau)
    assert abs(aware - undelayed) < 0.5 * abs(plain - undelayed)
