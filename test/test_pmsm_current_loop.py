"""The 20 kHz current loops with Table 1's gains: step response, anti-windup, decoupling."""

from __future__ import annotations

import numpy as np
import pytest

from ptos_sim.params import CurrentLoopParams, PmsmConfig
from ptos_sim.pmsm import PmsmPlant

TICK = 50e-6


def step_response(plant: PmsmPlant, iq_ref: float, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """i_q sampled every current-loop tick after a step of i_q* from 0 to ``iq_ref``."""
    n = round(duration / TICK)
    iq = np.empty(n)
    for k in range(n):
        plant.advance(iq_ref, TICK)
        iq[k] = plant.state()["iq"]
    return (np.arange(n) + 1) * TICK, iq


def step_metrics(t: np.ndarray, y: np.ndarray, final: float) -> dict[str, float]:
    """Rise time 10–90 %, overshoot [fraction] and 2 % settling time [s]."""
    rise = t[np.argmax(y >= 0.9 * final)] - t[np.argmax(y >= 0.1 * final)]
    outside = np.nonzero(np.abs(y - final) > 0.02 * abs(final))[0]
    settle = t[outside[-1] + 1] if len(outside) else t[0]
    return {"rise": float(rise), "overshoot": float(y.max() / final - 1.0), "settle": float(settle)}


def test_q_loop_step_with_table1_gains_is_stable_and_settles(capsys: pytest.CaptureFixture) -> None:
    """Locked rotor, i_q* 0 → 1 A. With R_s = 5.8 Ω, L = 11 mH the proportional path
    reaches ≈ k_p/(k_p + R_s) = 77 % within ~1 ms; the PI zero (200 rad/s) and the slow
    closed-loop pole (≈ 166 rad/s) bring the rest: rise ≈ 3.8 ms, no overshoot, 2 %
    settling ≈ 13.5 ms."""
    t, iq = step_response(PmsmPlant(speed_held=True), 1.0, 0.05)
    m = step_metrics(t, iq, 1.0)
    with capsys.disabled():
        print(f"\nq loop step (Table 1): rise {m['rise'] * 1e3:.2f} ms, "
              f"overshoot {max(0.0, m['overshoot']) * 100:.2f} %, settling (2 %) {m['settle'] * 1e3:.2f} ms")
    assert 2e-3 < m["rise"] < 5e-3
    assert m["overshoot"] < 0.01
    assert 8e-3 < m["settle"] < 20e-3
    # the first sample: u = (k_p + k_i + k_d)·e applied for one period, i ≈ u T_s / L
    assert iq[0] == pytest.approx((19.053 + 0.1905 + 18.1) * TICK / 0.011, rel=0.02)
    assert iq[-1] == pytest.approx(1.0, abs=1e-4)  # stable, zero steady-state error
    assert np.all(np.diff(iq) > -1e-12)  # monotone: no ringing


def test_d_loop_rejects_the_cross_coupling_at_speed() -> None:
    """At speed the q current drives i_d through ω L_q i_q; the d loop holds i_d ≈ 0."""
    plant = PmsmPlant(speed_held=True)
    plant.reset(speed=200.0)
    t, iq = step_response(plant, 1.0, 0.2)
    s = plant.state()
    assert abs(s["id"]) < 1e-4
    assert s["ud"] == pytest.approx(-4 * 200.0 * 0.011 * s["iq"], rel=1e-3)  # u_d = −ω L_q i_q
    assert iq[-1] == pytest.approx(1.0, abs=1e-3)


def test_anti_windup_speeds_recovery_from_voltage_saturation() -> None:
    """Near the no-load speed the q loop saturates (i_q limit ≈ 1.29 A at 360 rad/s). When
    i_q* drops to 0.5 A, the loop with conditional integration leaves the limit at once;
    without it the wound-up integral keeps i_q at the limit for ~100 ms."""
    recovery = {}
    for anti_windup in (True, False):
        config = PmsmConfig(current_loop=CurrentLoopParams(anti_windup=anti_windup))
        plant = PmsmPlant(config, speed_held=True)
        plant.reset(speed=360.0)
        step_response(plant, 1.5, 0.2)  # saturated for 200 ms
        assert plant.state()["iq"] == pytest.approx(1.292, abs=0.005)
        t, iq = step_response(plant, 0.5, 0.3)
        recovery[anti_windup] = t[np.argmax(iq < 0.6)]
        assert iq[-1] == pytest.approx(0.5, abs=1e-3)
    assert recovery[True] < 5e-3
    assert recovery[False] > 0.05


def test_decoupling_removes_the_back_emf_ramp_error() -> None:
    """Accelerating at constant i_q*, the back-EMF is a voltage ramp ψ p b i_q that the PI
    follows with error rate/K_i (K_i = k_i/T_s = 3810 V/(A·s)): about 14 % of i_q* here.
    The optional feed-forward decoupling removes it."""
    errors = {}
    for decoupling in (False, True):
        config = PmsmConfig(current_loop=CurrentLoopParams(decoupling=decoupling))
        plant = PmsmPlant(config)
        step_response(plant, 1.0, 0.04)
        errors[decoupling] = 1.0 - plant.state()["iq"]
    ramp_error = 0.712 / (1.5 * 4) * 4 * 1120 * 1.0 / (0.1905 / TICK)
    assert errors[False] == pytest.approx(ramp_error, rel=0.15)
    assert abs(errors[True]) < 0.02
