"""Identification of b, friction and load: synthetic runs with known answers (exact without
noise, inside the confidence interval with noise)."""

import math

import numpy as np
import pytest

from ptos_servo.analysis.identify import identify, input_kernel
from ptos_servo.errors import BagError

T = 0.002


def _commands(n, rng):
    """Bang-bang strokes out and back in both directions with a random dither [A]."""
    pattern = np.concatenate([np.full(40, 1.2), np.full(40, -1.2), np.full(40, -1.2), np.full(40, 1.2)])
    u = np.tile(pattern, n // pattern.size + 1)[:n]
    return u + rng.uniform(-0.2, 0.2, n)


def _simulate(u, b, a_v=0.0, a_c=0.0, a_L=0.0, tau=0.0, substeps=1):
    """y at the samples of y'' = b u(t - tau) - a_v y' - a_c sign(y') - a_L; with substeps = 1
    and a_v = a_c = 0 exactly (closed form per piece), else RK4 on `substeps` pieces a sample."""
    y, v, out = 0.0, 0.0, []
    u_prev = 0.0
    for uk in u:
        out.append(y)
        for value, length in ((u_prev, tau), (uk, T - tau)):
            h = length / substeps
            for _ in range(substeps if length > 0 else 0):
                if a_v == 0.0 and a_c == 0.0:
                    acc = b * value - a_L
                    y, v = y + v * h + 0.5 * acc * h * h, v + acc * h
                    continue

                def f(vv):
                    return b * value - a_v * vv - a_c * math.copysign(1.0, vv) * (abs(vv) > 1e-9) - a_L

                k1y, k1v = v, f(v)
                k2y, k2v = v + 0.5 * h * k1v, f(v + 0.5 * h * k1v)
                k3y, k3v = v + 0.5 * h * k2v, f(v + 0.5 * h * k2v)
                k4y, k4v = v + h * k3v, f(v + h * k3v)
                y += h / 6 * (k1y + 2 * k2y + 2 * k3y + k4y)
                v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        u_prev = uk
    return np.array(out)


def test_kernel_weights_sum_to_window_area():
    for h, tau in ((1, 0.0), (5, 0.0), (5, 0.0007), (3, 0.0031)):
        w, _ = input_kernel(T, h, tau)
        assert w.sum() == pytest.approx((h * T) ** 2, rel=1e-12)
    w, lo = input_kernel(T, 1, 0.0)  # y+ - 2y + y- = b T^2/2 (u_{k-1} + u_k)
    np.testing.assert_allclose(w[w > 0], [T * T / 2, T * T / 2], rtol=1e-12)


def test_noise_free_double_integrator_with_load_and_delay_is_exact():
    rng = np.random.default_rng(3)
    u = _commands(1200, rng)
    y = _simulate(u, b=1120.0, a_L=0.3 * 1120.0, tau=0.0006)
    fit = identify(y, u, T, v_min=0.5)
    # D_k and X_k are exact; only V_k (trapezoid rule on the samples) is not, which the
    # (free) viscous and Coulomb terms see at the 1e-7 level
    assert fit.b == pytest.approx(1120.0, rel=1e-8)
    assert fit.load == pytest.approx(0.3, abs=1e-6)
    assert fit.tau == pytest.approx(0.0006, abs=1e-7)
    assert abs(fit.coulomb) < 1e-6 and abs(fit.viscous) < 1e-6


def test_noise_free_friction_and_load():
    rng = np.random.default_rng(4)
    u = _commands(1200, rng)
    b, a_v, a_c, a_L = 1400.0, 2.0, 0.1 * 1400.0, 0.2 * 1400.0
    y = _simulate(u, b, a_v, a_c, a_L, tau=0.0, substeps=40)
    fit = identify(y, u, T, tau=0.0)
    assert fit.b == pytest.approx(b, rel=2e-3)
    assert fit.a_v == pytest.approx(a_v, rel=0.05)
    assert fit.coulomb == pytest.approx(0.1, abs=3e-3)
    assert fit.load == pytest.approx(0.2, abs=3e-3)


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_noisy_estimate_within_its_confidence_interval(seed):
    rng = np.random.default_rng(seed)
    u = _commands(3000, rng)
    b, a_L = 840.0, 0.15 * 840.0
    y = _simulate(u, b, a_L=a_L, tau=0.0004)
    quantum = 2 * math.pi / 10000
    y_meas = np.floor((y + rng.normal(0.0, 2e-4, y.size)) / quantum) * quantum
    fit = identify(y_meas, u, T, confidence=0.999)
    assert abs(fit.b - b) <= fit.ci["b"]
    assert abs(fit.a_L - a_L) <= fit.ci["a_L"]
    assert 0.0 < fit.ci["b"] < 1e-3 * b  # informative
    # the noise the residual implies: the injected noise and the quantisation's q^2/12
    assert fit.noise_std == pytest.approx(math.sqrt(2e-4**2 + quantum**2 / 12), rel=0.1)


def test_confidence_interval_covers_at_its_level():
    # 40 noisy runs: the 95 % interval covers the true b in at least 80 % of them, and the
    # errors scaled by their standard error have a spread near 1 (not a vacuous interval)
    b, scaled, covered = 1120.0, [], 0
    for seed in range(40):
        rng = np.random.default_rng(200 + seed)
        u = _commands(1500, rng)
        y = _simulate(u, b) + rng.normal(0.0, 3e-4, u.size)
        fit = identify(y, u, T, tau=0.0)
        covered += abs(fit.b - b) <= fit.ci["b"]
        scaled.append((fit.b - b) / (fit.ci["b"] / 1.96))
    assert covered >= 32
    assert 0.6 < float(np.std(scaled)) < 1.4


def test_too_few_moving_windows_is_an_error():
    y = np.zeros(200)
    with pytest.raises(BagError, match="usable windows"):
        identify(y, np.zeros(200), T)
