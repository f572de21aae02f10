"""Accuracy of RK4 at the 50 µs PWM period: against a finer step and against DOP853."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ptos_sim.load import StepLoad
from ptos_sim.motor import MotorCoefficients, for_step, motor_step
from ptos_sim.params import MotorParams
from ptos_sim.pmsm import PmsmPlant

H = 50e-6


def pmsm_22(m: MotorParams, u_d: float, u_q: float, t_load: float):
    """(22) restated from the equations sheet, independently of ptos_sim.motor."""
    p, J = m.pole_pairs, m.k_t / m.b

    def rhs(t: float, x: np.ndarray) -> list[float]:
        theta, w_r, i_d, i_q = x
        w = p * w_r
        return [
            w_r,
            (m.k_t * i_q - m.k_b * w_r - t_load) / J,
            (u_d - m.R_s * i_d + w * m.L_q * i_q) / m.L_d,
            (u_q - m.R_s * i_q - w * m.L_d * i_d - w * m.psi) / m.L_q,
        ]

    return rhs


@pytest.mark.parametrize(
    "motor", [MotorParams(), MotorParams(k_b=2e-3, L_d=0.009, L_q=0.013, R_s=3.0)]
)
def test_rk4_step_matches_dop853_on_held_voltages(motor: MotorParams) -> None:
    """Open loop: piecewise-constant voltages over 20 ms from 150 rad/s, ω up to ~600
    electrical rad/s; RK4 at 50 µs vs DOP853 with rtol 1e-12 on each interval."""
    step = for_step(MotorCoefficients.of(motor), H)
    x = (0.3, 150.0, 0.2, -0.5)
    ref = np.array(x)
    rng = np.random.default_rng(4)
    for _ in range(20):
        u_d, u_q, t_load = rng.uniform(-40, 40), rng.uniform(20, 150), rng.uniform(0, 0.6)
        for _ in range(20):  # hold each input for 1 ms
            x = motor_step(*x, u_d, u_q, t_load, step, H)
        sol = solve_ivp(pmsm_22(motor, u_d, u_q, t_load), (0.0, 20 * H), ref,
                        method="DOP853", rtol=1e-12, atol=1e-12)
        ref = sol.y[:, -1]
    scale = np.array([1.0, 100.0, 1.0, 1.0])  # rad, rad/s, A, A
    assert np.max(np.abs(np.array(x) - ref) / scale) < 1e-7


def test_closed_loop_at_50us_matches_a_ten_times_finer_integration() -> None:
    """The whole drive (current loops at 20 kHz) with 1 and 10 RK4 substeps per period:
    a 0.2 s move with i_q* steps and a load step agrees to ~1e-8 rad (a count is 6e-4)."""
    load = StepLoad(0.0, times=(0.05,), levels=(0.24,))
    coarse, fine = PmsmPlant(load=load), PmsmPlant(load=load, substeps=10)
    peak_speed = 0.0
    for k in range(100):
        iq_ref = 1.5 if k < 40 else (-1.5 if k < 70 else 0.3)
        coarse.advance(iq_ref, 0.002)
        fine.advance(iq_ref, 0.002)
        peak_speed = max(peak_speed, abs(fine.speed))
    a, b = coarse.state(), fine.state()
    assert a["angle"] == pytest.approx(b["angle"], abs=1e-7)  # one count = 6.3e-4 rad
    assert a["speed"] == pytest.approx(b["speed"], abs=1e-6)
    assert a["iq"] == pytest.approx(b["iq"], abs=1e-9)
    assert a["id"] == pytest.approx(b["id"], abs=1e-9)
    assert peak_speed > 100.0  # a real move, not a trivial comparison
