"""Motor (22) behind the current loops: locked rotor, free rotor, back-EMF, voltage limit."""

from __future__ import annotations

import math

import pytest

from ptos_sim.params import MotorParams, PmsmConfig
from ptos_sim.pmsm import PmsmPlant

T = 0.002  # the position controller's sample period [s]
MOTOR = MotorParams()


def run(plant: PmsmPlant, iq_ref: float, duration: float) -> None:
    for _ in range(round(duration / T)):
        plant.advance(iq_ref, T)


def test_locked_rotor_iq_tracks_without_error_and_torque_is_kt_iq() -> None:
    plant = PmsmPlant(speed_held=True)  # speed held at 0: a locked rotor
    for iq_ref in (1.0, -0.4, 1.5):
        run(plant, iq_ref, 0.15)
        s = plant.state()
        assert s["iq"] == pytest.approx(iq_ref, abs=1e-6)
        assert abs(s["id"]) < 1e-9
        assert plant.torque == pytest.approx(MOTOR.k_t * iq_ref, abs=1e-6)
        # at standstill the steady-state voltage is the resistive drop alone
        assert s["uq"] == pytest.approx(MOTOR.R_s * iq_ref, rel=1e-5)
        assert s["speed"] == 0.0


def test_free_rotor_acceleration_is_b_times_iq() -> None:
    plant = PmsmPlant()
    run(plant, 1.0, 0.03)  # current loop settled onto its ramp-tracking level
    w0, t0, iq0 = plant.speed, plant.time, plant.state()["iq"]
    run(plant, 1.0, 0.02)
    iq_mean = 0.5 * (iq0 + plant.state()["iq"])
    acceleration = (plant.speed - w0) / (plant.time - t0)
    assert acceleration == pytest.approx(MOTOR.b * iq_mean, rel=0.01)
    # and the position is the integral of the speed (θ ≈ ½ a t² from rest)
    assert plant.position > 0.0


def test_power_balance_gives_torque_kt_iq_while_accelerating() -> None:
    """1.5 (u_d i_d + u_q i_q − R_s |i|²) = T_e ω_r with T_e = k_t i_q (currents steady)."""
    plant = PmsmPlant()
    run(plant, 1.0, 0.05)
    s = plant.state()
    p_airgap = 1.5 * (s["ud"] * s["id"] + s["uq"] * s["iq"] - MOTOR.R_s * (s["id"] ** 2 + s["iq"] ** 2))
    assert p_airgap == pytest.approx(MOTOR.k_t * s["iq"] * s["speed"], rel=0.01)


@pytest.mark.parametrize("speed", [50.0, 150.0, -100.0])
def test_back_emf_at_constant_speed_is_psi_omega(speed: float) -> None:
    plant = PmsmPlant()
    plant.reset(speed=speed)
    run(plant, 0.0, 0.15)  # the q loop builds up u_q (braking briefly), then i_q* = 0 holds
    w_before = plant.speed
    run(plant, 0.0, 0.01)
    s = plant.state()
    assert s["speed"] == pytest.approx(w_before, rel=1e-5)  # constant speed: no torque
    assert abs(s["speed"]) > 0.5 * abs(speed)
    assert abs(s["iq"]) < 1e-4 and abs(s["id"]) < 1e-4
    # the q loop's integral holds u_q = ψ ω (ω = p ω_r) with i ≈ 0
    assert s["uq"] == pytest.approx(MOTOR.psi * MOTOR.pole_pairs * s["speed"], rel=1e-3)


def iq_limit_closed_form(omega_r: float) -> float:
    """Largest steady i_q with i_d = 0 and |u| = V_dc/√3:
    (R_s i_q + ω ψ)² + (ω L_q i_q)² = u_max², ω = p ω_r."""
    m, we = MOTOR, MOTOR.pole_pairs * omega_r
    a = m.R_s**2 + (we * m.L_q) ** 2
    b = 2.0 * m.R_s * we * m.psi
    c = (we * m.psi) ** 2 - m.u_dq_max**2
    return (-b + math.sqrt(b * b - 4.0 * a * c)) / (2.0 * a)


def test_voltage_limit_reduces_achievable_iq_at_high_speed() -> None:
    no_load_speed = MOTOR.u_dq_max / (MOTOR.psi * MOTOR.pole_pairs)  # ≈ 378 rad/s
    achieved = []
    for speed in (0.0, 300.0, 360.0, 370.0, 376.0):
        plant = PmsmPlant(speed_held=True)
        plant.reset(speed=speed)
        run(plant, 1.5, 0.2)
        s = plant.state()
        achieved.append(s["iq"])
        expected = min(1.5, iq_limit_closed_form(speed))
        assert s["iq"] == pytest.approx(expected, rel=0.01, abs=2e-3), speed
        if expected < 1.5:  # voltage-limited: the vector sits on the SVPWM circle
            assert math.hypot(s["ud"], s["uq"]) == pytest.approx(MOTOR.u_dq_max, rel=1e-9)
    assert achieved[0] == pytest.approx(1.5, abs=1e-6)
    assert all(b < a for a, b in zip(achieved[1:], achieved[2:]))
    assert achieved[-1] < 0.2  # 376 rad/s: back-EMF 178.5 V of the 179.6 V available
    assert no_load_speed == pytest.approx(378.4, abs=0.5)


def test_free_rotor_runs_up_to_the_voltage_limited_no_load_speed() -> None:
    plant = PmsmPlant()
    run(plant, 1.5, 1.0)
    no_load_speed = MOTOR.u_dq_max / (MOTOR.psi * MOTOR.pole_pairs)
    assert plant.speed == pytest.approx(no_load_speed, rel=2e-3)
    assert abs(plant.state()["iq"]) < 0.01


def test_load_and_viscous_friction_enter_as_the_disturbance() -> None:
    config = PmsmConfig(motor=MotorParams(k_b=1e-3), load_torque=0.24)
    plant = PmsmPlant(config)
    plant.reset(speed=10.0)
    assert plant.disturbance == pytest.approx(-(1e-3 * 10.0 + 0.24) / 0.712, rel=1e-12)
    run(plant, 0.0, 0.01)  # the load decelerates the rotor at b·d
    assert plant.speed < 10.0
    assert plant.state()["load_torque"] == 0.24
