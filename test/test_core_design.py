"""Design margins of the linear zone: against the controller simulated step by step, the
separation principle, and stability boundaries computed by hand."""

import math

import numpy as np
import pytest

from ptos_servo.core.controller import PtosController
from ptos_servo.core.design import (FINE, OVERSHOOT, UNSTABLE, analyse, b_ratio_range,
                                    continuous_delay_margin, delay_margin, linear_loop,
                                    observer_poles, plant_zoh, stability_map, step_responses)
from ptos_servo.core.sampled import butterworth_poles
from ptos_servo.core.params import PtosParams
from ptos_servo.closedloop.simulate import simulate
from ptos_sim.double_integrator import DoubleIntegrator

P = PtosParams()
STEP = 0.5  # rad, inside the linear zone (|e| <= y_l = 1.2): u never saturates


def _brute_force(params, b_ratio, tau, steps):
    """The real controller on the exact plant, the delay applied by splitting each sample."""
    plant = DoubleIntegrator(b=b_ratio * params.b)
    plant.reset()
    ctrl = PtosController(params)
    ctrl.reset(0.0)
    u_prev, ys = 0.0, []
    for _ in range(steps):
        ys.append(plant.position)
        out = ctrl.step(plant.encoder_position(), STEP)
        assert abs(out.u_unsaturated) < params.u_max and abs(out.e) <= params.y_l
        plant.advance(u_prev, tau)
        plant.advance(out.u_applied, params.T - tau)
        u_prev = out.u_applied
    return np.array(ys)


def test_undelayed_loop_matches_simulate():
    trace = simulate(P, DoubleIntegrator(b=P.b), STEP, 0.4)
    assert np.all(np.abs(trace.u_unsat) < P.u_max)
    y = step_responses([linear_loop(P)], STEP, trace.t.size)[0]
    np.testing.assert_allclose(y, trace.y, atol=1e-12)


@pytest.mark.parametrize("b_ratio, tau, modelled", [(1.0, 0.0007, 0.0), (0.8, 0.0013, 0.0),
                                                     (1.3, 0.0, 0.0), (1.0, 0.0007, 0.0007),
                                                     (1.2, 0.0015, 0.001)])
def test_delayed_loop_matches_brute_force(b_ratio, tau, modelled):
    params = P.replace(input_delay=modelled)
    expected = _brute_force(params, b_ratio, tau, 200)
    y = step_responses([linear_loop(params, b_ratio, tau)], STEP, 200)[0]
    np.testing.assert_allclose(y, expected, atol=1e-11)


def test_plant_zoh_splits_the_sample_exactly():
    # closed form: u_new acts for T - tau, u_old for tau (first)
    b, T, tau = 1000.0, 0.002, 0.0005
    phi, g_new, g_old, m = plant_zoh(b, T, tau)
    h = T - tau
    assert m == 0
    np.testing.assert_allclose(phi, [[1.0, T], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(g_new, [b * h * h / 2, b * h], rtol=1e-12)
    np.testing.assert_allclose(g_old, [b * tau * tau / 2 + b * tau * h, b * tau], rtol=1e-12)
    # a delay of 1.25 T: one whole sample plus a quarter
    _, g_new2, g_old2, m2 = plant_zoh(b, T, T + tau)
    assert m2 == 1
    np.testing.assert_allclose(g_new2, g_new, rtol=1e-12)
    np.testing.assert_allclose(g_old2, g_old, rtol=1e-12)


def test_plant_zoh_is_the_matrix_exponential():
    from scipy.linalg import expm

    b, T, tau = 1000.0, 0.002, 0.0013
    aug = np.zeros((3, 3))
    aug[0, 1], aug[1, 2] = 1.0, b
    phi, g_new, g_old, _ = plant_zoh(b, T, tau)
    late, early = expm(aug * (T - tau)), expm(aug * tau)
    np.testing.assert_allclose(phi, expm(aug * T)[:2, :2], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(g_new, late[:2, 2], rtol=1e-13)
    np.testing.assert_allclose(g_old, late[:2, :2] @ early[:2, 2], rtol=1e-13)


def test_nominal_poles_are_state_feedback_and_observer_poles():
    # exact model, no delay: separation principle -> eig(Phi - Gamma K) and eig(F)
    phi, gamma, _, _ = plant_zoh(P.b, P.T, 0.0)
    k = np.array([P.k1, P.k2])
    expected = np.concatenate([np.linalg.eigvals(phi - np.outer(gamma, k)),
                               np.exp(np.array(butterworth_poles(P.omega_o)) * P.T)])
    got = linear_loop(P).poles()
    assert got.size == 4
    for z in expected:
        assert np.min(np.abs(got - z)) < 1e-7


def test_delay_aware_observer_restores_the_separation_principle():
    # plant delay = modelled delay: the observer error obeys e+ = F e exactly, so the loop's
    # poles are those of the delayed state feedback [[Phi - G_new K, G_old], [-K, 0]] and F's
    tau = 0.0009
    phi, g_new, g_old, _ = plant_zoh(P.b, P.T, tau)
    k = np.array([P.k1, P.k2])
    feedback = np.block([[phi - np.outer(g_new, k), g_old[:, None]], [-k[None, :], np.zeros((1, 1))]])
    expected = np.concatenate([np.linalg.eigvals(feedback),
                               np.exp(np.array(butterworth_poles(P.omega_o)) * P.T)])
    got = linear_loop(P.replace(input_delay=tau), 1.0, tau).poles()
    for z in expected[np.abs(expected) > 1e-9]:
        assert np.min(np.abs(got - z)) < 1e-6
    assert got.size == np.count_nonzero(np.abs(expected) > 1e-9)


def test_state_feedback_b_range_is_jury_bound():
    # z^2 - (2 - rho b (k2 T + k1 T^2/2)) z + 1 - rho b k2 T + rho b k1 T^2/2: 0 < rho < 2/(b k2 T)
    low, high = b_ratio_range(P, observer=False, high=64.0)
    assert low is None
    assert high == pytest.approx(2.0 / (P.b * P.k2 * P.T), rel=1e-9)


def test_state_feedback_delay_margin_tends_to_continuous():
    # T -> 0: the sampled loop's margin -> the continuous phase margin / crossover, less
    # the ZOH's effective delay T/2
    p = PtosParams(T=5e-4, omega_o=110.0)
    expected = continuous_delay_margin(p)
    got = delay_margin(p, observer=False, max_delay=2.0 * expected, resolution=1)
    assert got == pytest.approx(expected - p.T / 2, rel=1e-4)
    assert got == pytest.approx(expected, rel=2e-2)
    # at T = 2 ms the ZOH costs about T/2 of it
    coarse = delay_margin(P, observer=False)
    assert coarse == pytest.approx(continuous_delay_margin(P) - P.T / 2, rel=0.05)


def test_delay_margin_is_the_stability_boundary():
    tau = delay_margin(P)
    assert 0.0 < tau < 10 * P.T
    assert linear_loop(P, 1.0, 0.99 * tau).stable
    assert not linear_loop(P, 1.0, 1.01 * tau).stable


def test_b_range_edges_are_boundaries():
    low, high = b_ratio_range(P)
    assert high is not None and 1.0 < high
    assert linear_loop(P, 0.999 * high).stable and not linear_loop(P, 1.001 * high).stable
    if low is not None:
        assert linear_loop(P, 1.001 * low).stable and not linear_loop(P, 0.999 * low).stable


def test_unstable_point_diverges_in_simulation():
    # beyond the b range the brute-force linear simulation grows
    _, high = b_ratio_range(P)
    y = step_responses([linear_loop(P, 1.05 * high)], STEP, 2000)[0]
    assert np.max(np.abs(y[-100:] - STEP)) > 10 * np.max(np.abs(y[:100] - STEP))


def test_observer_poles_are_the_design():
    z, s = observer_poles(P)
    np.testing.assert_allclose(sorted(s, key=lambda c: c.imag),
                               sorted(butterworth_poles(P.omega_o), key=lambda c: c.imag), rtol=1e-9)
    np.testing.assert_allclose(np.abs(z), math.exp(-P.omega_o / math.sqrt(2) * P.T), rtol=1e-12)


def test_stability_map_classes():
    tau = delay_margin(P)
    m = stability_map(P, np.array([1.0, 1.0 / P.zeta**4]), np.array([0.0, 1.2 * tau]), duration=0.6)
    assert m.classes.shape == (2, 2)
    assert m.classes[0, 0] == FINE  # the paper's design: zeta = 0.8, a small overshoot
    assert m.classes[0, 1] == UNSTABLE and m.classes[1, 1] == UNSTABLE
    y = step_responses([linear_loop(P)], P.y_l / 2, 300)[0]
    assert m.overshoot[0, 0] == pytest.approx(max(0.0, 100 * (y.max() / (P.y_l / 2) - 1)))
    # a much larger plant gain rings: zeta_eff = zeta / sqrt(rho) -> overshoot
    m2 = stability_map(P, np.array([3.0]), np.array([0.0]), duration=0.6)
    assert m2.classes[0, 0] in (OVERSHOOT, UNSTABLE)


def test_analyse_reports_gains_and_margins():
    out = analyse(P)
    assert out["gains"]["k1"] == pytest.approx(1.52, abs=5e-3)
    assert out["gains"]["k2"] == pytest.approx(0.05894, abs=5e-5)
    assert out["gains"]["J_p"] == pytest.approx(30.95, abs=0.01)
    assert out["gains"]["e_m"] is None
    assert out["loop"]["spectral_radius"] < 1.0
    assert out["loop"]["delay_margin"] > 0.0
