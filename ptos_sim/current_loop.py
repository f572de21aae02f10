"""The drive's 20 kHz dq current loops (Section 5, Table 1) running the motor (22).

Discrete PID, per axis x ∈ {q, d}, executed once per PWM period T_s at sample k:

    e_k = i_x*  − i_x(k T_s)                 (currents sampled at the start of the period)
    S_k = S_{k−1} + e_k                      (per-sample integral: a plain sum)
    u_k = k_p e_k + k_i S_k + k_d (e_k − e_{k−1})     [V]

and the voltage vector (u_d, u_q) is applied, after the inverter limit
(:func:`ptos_sim.inverter.limit_voltage`), over [k T_s, (k+1) T_s) without computation delay.

Why Table 1's gains are per-sample: with k_p = 19.053 V/A the loop crosses over near
k_p/L ≈ 1.7e3 rad/s. Read as continuous gains, k_i = 0.1905 V/(A·s) would put the PI zero at
k_i/k_p = 0.01 rad/s (no integral action at all) and k_d = 18.1 V·s/A would be 1600 times
the motor's inductance (the loop would be a pure differentiator). As per-sample gains they
are K_i = k_i/T_s = 3810 V/(A·s) (PI zero at 200 rad/s, below the electrical pole
R_s/L ≈ 527 1/s) and K_d = k_d·T_s = 0.9 mV·s/A (a small lead next to L = 11 mH): exactly
the magnitudes of a tuned current loop. The d loop (43.301, 0.1443, 0) reads the same way.

Anti-windup (``anti_windup=True``): conditional integration. When the inverter cuts an
axis's voltage (d priority, see :mod:`ptos_sim.inverter`), that axis does not integrate a
sample whose error has the sign of its unsaturated command (S_k = S_{k−1}), so the integral cannot wind up while the voltage
is exhausted (e.g. at high speed, where the back-EMF ψ·ω approaches V_dc/√3).

Optional decoupling (``decoupling=True``, off by default as in the paper): the
feed-forward u_q += ω (L_d i_d + ψ), u_d −= ω L_q i_q from the sampled currents and speed.

:func:`run_ticks` works on floats (one motor, the hot path, no numpy) and on numpy arrays
(a batch), using arithmetic only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, NamedTuple

from ptos_sim.inverter import any_true, limit_voltage
from ptos_sim.motor import MotorCoefficients, for_step, motor_step
from ptos_sim.params import CurrentLoopParams, MotorParams

#: External torque T_ext(t, ω_r) [N·m] (load plus friction), sampled once per tick.
TorqueFunction = Callable[[float, Any], Any]


class LoopCoefficients(NamedTuple):
    """Gains and limits of the two PID loops; floats for one motor, arrays for a batch."""

    kp_q: Any
    ki_q: Any
    kd_q: Any
    kp_d: Any
    ki_d: Any
    kd_d: Any
    #: inverter limit V_dc/√3 [V]
    u_max: Any
    #: 1.0 to freeze the integral under saturation, 0.0 not to
    anti_windup: Any
    #: 1.0 to add the dq decoupling feed-forward, 0.0 not to
    decoupling: Any
    #: p L_d, p L_q, p ψ [V·s/rad per rad/s of ω_r] for the decoupling
    p_ld: Any
    p_lq: Any
    p_psi: Any

    @classmethod
    def of(cls, loop: CurrentLoopParams, motor: MotorParams) -> "LoopCoefficients":
        p = float(motor.pole_pairs)
        return cls(
            kp_q=loop.kp_q,
            ki_q=loop.ki_q,
            kd_q=loop.kd_q,
            kp_d=loop.kp_d,
            ki_d=loop.ki_d,
            kd_d=loop.kd_d,
            u_max=motor.u_dq_max,
            anti_windup=1.0 if loop.anti_windup else 0.0,
            decoupling=1.0 if loop.decoupling else 0.0,
            p_ld=p * motor.L_d,
            p_lq=p * motor.L_q,
            p_psi=p * motor.psi,
        )


@dataclass
class DriveState:
    """The motor's state and the PID memories (floats, or arrays for a batch)."""

    theta: Any = 0.0
    omega_r: Any = 0.0
    i_d: Any = 0.0
    i_q: Any = 0.0
    #: integrals S_{k−1} and previous errors e_{k−1} per axis
    s_d: Any = 0.0
    s_q: Any = 0.0
    e_d: Any = 0.0
    e_q: Any = 0.0
    #: last applied (limited) voltages [V] and sampled external torque [N·m]
    u_d: Any = 0.0
    u_q: Any = 0.0
    t_ext: Any = 0.0


def run_ticks(
    x: DriveState,
    iq_ref: Any,
    n: int,
    t0: float,
    h: float,
    motor: MotorCoefficients,
    loop: LoopCoefficients,
    torque: TorqueFunction,
    substeps: int = 1,
) -> None:
    """Run ``n`` current-loop periods of length ``h`` [s] from time ``t0`` with i_q* = iq_ref
    [A] and i_d* = 0, updating ``x`` in place. ``substeps`` > 1 splits each motor
    integration step (a finer reference for tests; the controller still runs once per h)."""
    theta, w, i_d, i_q = x.theta, x.omega_r, x.i_d, x.i_q
    s_d, s_q, e_d1, e_q1 = x.s_d, x.s_q, x.e_d, x.e_q
    u_d, u_q, t_ext = x.u_d, x.u_q, x.t_ext
    kp_q, ki_q, kd_q, kp_d, ki_d, kd_d, u_max, aw, dec, p_ld, p_lq, p_psi = loop
    h_sub = h / substeps
    step = for_step(motor, h_sub)
    decouple, anti_windup = any_true(dec), any_true(aw)
    for k in range(n):
        t_ext = torque(t0 + k * h, w)
        # PID on the sampled currents
        e_q = iq_ref - i_q
        e_d = -i_d
        s_q1 = s_q + e_q
        s_d1 = s_d + e_d
        v_q = kp_q * e_q + ki_q * s_q1 + kd_q * (e_q - e_q1)
        v_d = kp_d * e_d + ki_d * s_d1 + kd_d * (e_d - e_d1)
        if decouple:
            v_q = v_q + dec * w * (p_ld * i_d + p_psi)
            v_d = v_d - dec * w * p_lq * i_q
        u_d, u_q, sat_d, sat_q = limit_voltage(v_d, v_q, u_max)
        # conditional integration: keep S_{k-1} on an axis pushing further into its limit
        if anti_windup and (any_true(sat_q) or any_true(sat_d)):
            s_q = s_q1 - aw * sat_q * (e_q * v_q > 0) * e_q
            s_d = s_d1 - aw * sat_d * (e_d * v_d > 0) * e_d
        else:
            s_q, s_d = s_q1, s_d1
        e_q1, e_d1 = e_q, e_d
        for _ in range(substeps):
            theta, w, i_d, i_q = motor_step(theta, w, i_d, i_q, u_d, u_q, t_ext, step, h_sub)
    x.theta, x.omega_r, x.i_d, x.i_q = theta, w, i_d, i_q
    x.s_d, x.s_q, x.e_d, x.e_q = s_d, s_q, e_d1, e_q1
    x.u_d, x.u_q, x.t_ext = u_d, u_q, t_ext
