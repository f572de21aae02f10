"""Extended state observer: pole placement, exactness on the ZOH model, the paper variant's bias."""

import math

import numpy as np
import pytest

from ptos_servo.core.observer import ExtendedStateObserver
from ptos_servo.core.sampled import butterworth_poles
from ptos_servo.core.params import PtosParams
from ptos_sim.double_integrator import DoubleIntegrator


@pytest.mark.parametrize("omega_o", [50.0, 110.0, 250.0])
def test_zoh_poles_are_mapped_butterworth(omega_o):
    p = PtosParams(omega_o=omega_o)
    f, _, _ = ExtendedStateObserver(p).matrices
    expected = sorted(np.exp(np.array(butterworth_poles(omega_o)) * p.T), key=lambda z: z.imag)
    got = sorted(np.linalg.eigvals(f), key=lambda z: z.imag)
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_paper_variant_poles_are_mapped_butterworth():
    p = PtosParams(observer="paper")
    f, _, _ = ExtendedStateObserver(p).matrices
    expected = sorted(np.exp(np.array(butterworth_poles(110.0)) * p.T), key=lambda z: z.imag)
    np.testing.assert_allclose(sorted(np.linalg.eigvals(f), key=lambda z: z.imag), expected, atol=1e-12)


def _run(params, plant, u_of_k, n):
    obs = ExtendedStateObserver(params, plant.encoder_position())
    errors = []
    u_prev = 0.0
    for k in range(n):
        v_hat, d_hat = obs.update(plant.encoder_position(), u_prev)
        errors.append((v_hat - plant.speed, d_hat - plant.disturbance))
        u_prev = u_of_k(k)
        plant.advance(u_prev, params.T)
    return np.array(errors)


def test_zoh_converges_exactly_to_constant_disturbance():
    p = PtosParams()
    plant = DoubleIntegrator(disturbance=0.3)
    plant.reset(position=1.0, speed=5.0)
    rng = np.random.default_rng(1)
    inputs = rng.uniform(-1.5, 1.5, 400)
    err = _run(p, plant, lambda k: inputs[k], 400)
    # error decays like |z|^k = exp(-omega_o k T / sqrt 2): 1e-12 of its start after 0.5 s
    assert np.abs(err[-50:, 0]).max() < 1e-8
    assert np.abs(err[-50:, 1]).max() < 1e-10


def test_zoh_error_follows_designed_decay_rate():
    p = PtosParams()
    plant = DoubleIntegrator(disturbance=0.5)
    plant.reset()
    err = _run(p, plant, lambda k: 1.0, 200)
    rate = math.exp(-110.0 / math.sqrt(2.0) * p.T)
    # the d error envelope shrinks by |z|^50 over 50 samples (|z| = exp(-omega_o T / sqrt 2))
    ratio = np.abs(err[50:150, 1]).max() / np.abs(err[:100, 1]).max()
    assert ratio == pytest.approx(rate**50, rel=0.25)


def test_zoh_exact_and_paper_variant_biased_at_constant_speed():
    # coasting at v = 50 rad/s, d = 0: the ZOH design is exact; the paper's continuous form
    # with y held over the sample lags y by ~T/2 and is biased by
    # v * [sqrt(2) omega_o T / 2, omega_o^2 T / (2 b)] to first order in T
    v = 50.0
    results = {}
    for variant in ("zoh", "paper"):
        plant = DoubleIntegrator()
        plant.reset(speed=v)
        p = PtosParams(observer=variant)
        obs = ExtendedStateObserver(p, 0.0)
        obs.reset(0.0, v_hat=v)
        for _ in range(300):
            plant.advance(0.0, p.T)
            obs.update(plant.encoder_position(), 0.0)
        results[variant] = (obs.v_hat - v, obs.d_hat)
    assert abs(results["zoh"][0]) < 1e-9 and abs(results["zoh"][1]) < 1e-12
    p = PtosParams()
    assert results["paper"][0] == pytest.approx(v * math.sqrt(2) * p.omega_o * p.T / 2, rel=0.1)
    assert results["paper"][1] == pytest.approx(v * p.omega_o**2 * p.T / (2 * p.b), rel=0.1)


def test_reset_and_lost_sample_prediction():
    p = PtosParams()
    obs = ExtendedStateObserver(p)
    obs.reset(2.0, v_hat=10.0, d_hat=0.1)
    assert (obs.v_hat, obs.d_hat, obs.position) == (10.0, 0.1, 2.0)
    expected_y = 2.0 + p.T * 10.0 + 0.5 * p.b * p.T**2 * (0.5 + 0.1)
    v_hat, d_hat = obs.update(None, 0.5)
    assert obs.position == pytest.approx(expected_y, rel=1e-15)
    # no innovation: pure model propagation of the ZOH model
    assert v_hat == pytest.approx(10.0 + p.b * p.T * 0.6, rel=1e-12)
    assert d_hat == pytest.approx(0.1, rel=1e-12)


def test_configure_keeps_estimates():
    obs = ExtendedStateObserver(PtosParams())
    obs.reset(0.0, v_hat=3.0, d_hat=0.2)
    obs.configure(PtosParams(b=840.0, observer="paper"))
    assert (obs.v_hat, obs.d_hat, obs.variant) == (3.0, 0.2, "paper")
