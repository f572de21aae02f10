"""The PMSM model (22) in the rotor dq frame and its integration over one PWM period.

    θ̇_r = ω_r
    ω̇_r = (k_t i_q − k_b ω_r − T_ext) / J          T_ext = T_L + Coulomb friction
    i̇_q = (U_q − R_s i_q − ω L_d i_d − ω ψ) / L_q
    i̇_d = (U_d − R_s i_d + ω L_q i_q) / L_d          ω = p ω_r

Integration: classical fourth-order Runge–Kutta over one current-loop period T_s = 50 µs,
with the inverter voltages and the external torque held (the drive's zero-order hold).
Why RK4 rather than an exact matrix exponential: the model is bilinear (ω·i coupling), so an
exact discretisation exists only for frozen speed, and the speed-dependent terms would have
to be held per step (first-order error). RK4 treats the whole coupled state consistently
and is fourth-order. Its accuracy at this step: the fastest eigenvalues are
−R_s/L ± jω with R_s/L ≈ 527 1/s and ω ≤ p·ω_r,max ≈ 1500 rad/s, so |λ|·T_s ≤ 0.08, far
inside RK4's stability region (|λT| < 2.8) with a local relative error ~ (λT)⁵/120 < 1e-7;
``test_pmsm_integration`` checks it against a ten-times finer step and against scipy's
DOP853 on (22) restated independently in the test. The electrical time constant L/R ≈ 1.9 ms is 38 steps.

The functions use arithmetic only, so the same code steps one motor (floats: the fast
path, no numpy) or a batch (numpy arrays, one element per motor).
"""

from __future__ import annotations

from typing import Any, NamedTuple

from ptos_sim.params import MotorParams


class MotorCoefficients(NamedTuple):
    """Precomputed coefficients of (22); floats for one motor, arrays for a batch."""

    #: b = k_t / J [rad/s² per A]
    b: Any
    #: k_b / J [1/s]
    kb_over_j: Any
    #: 1 / J [1/(kg·m²)]
    inv_j: Any
    #: R_s / L_q, R_s / L_d [1/s]
    r_over_lq: Any
    r_over_ld: Any
    #: 1 / L_q, 1 / L_d [1/H]
    inv_lq: Any
    inv_ld: Any
    #: p L_d / L_q, p L_q / L_d, p ψ / L_q (speed couplings per rad/s of ω_r)
    p_ld_over_lq: Any
    p_lq_over_ld: Any
    p_psi_over_lq: Any

    @classmethod
    def of(cls, m: MotorParams) -> "MotorCoefficients":
        p = float(m.pole_pairs)
        return cls(
            b=m.b,
            kb_over_j=m.k_b / m.J,
            inv_j=1.0 / m.J,
            r_over_lq=m.R_s / m.L_q,
            r_over_ld=m.R_s / m.L_d,
            inv_lq=1.0 / m.L_q,
            inv_ld=1.0 / m.L_d,
            p_ld_over_lq=p * m.L_d / m.L_q,
            p_lq_over_ld=p * m.L_q / m.L_d,
            p_psi_over_lq=p * m.psi / m.L_q,
        )

    def with_speed_held(self) -> "MotorCoefficients":
        """The same motor with its speed held constant by an ideal dynamometer (infinite
        inertia): ω̇_r = 0, so θ_r advances at the initial speed; speed 0 is a locked rotor."""
        return self._replace(b=0.0 * self.b, kb_over_j=0.0 * self.kb_over_j, inv_j=0.0 * self.inv_j)


def for_step(c: MotorCoefficients, h: float) -> MotorCoefficients:
    """The coefficients of (22) pre-multiplied by half the step, g = h/2 [s], so that each
    RK4 stage of :func:`motor_step` with step ``h`` costs the fewest operations."""
    g = 0.5 * h
    return MotorCoefficients(*(g * v for v in c))


def motor_step(
    theta: Any,
    omega_r: Any,
    i_d: Any,
    i_q: Any,
    u_d: Any,
    u_q: Any,
    t_ext: Any,
    s: MotorCoefficients,
    h: float,
) -> tuple[Any, Any, Any, Any]:
    """One RK4 step of (22) of length ``h`` [s] with u_d, u_q [V] and T_ext [N·m] held;
    ``s`` = :func:`for_step` (coefficients, h).

    Returns the new (θ_r [rad], ω_r [rad/s], i_d [A], i_q [A]). Each stage k̃ = (h/2)·f(x)
    is evaluated with the pre-scaled coefficients ``s``; then the RK4 update
    x⁺ = x + (k̃₁ + 2k̃₂ + 2k̃₃ + k̃₄)/3 with stage points x + k̃₁, x + k̃₂, x + 2k̃₃.
    """
    b, kbj, rq, rd = s.b, s.kb_over_j, s.r_over_lq, s.r_over_ld
    cq, cd, ce = s.p_ld_over_lq, s.p_lq_over_ld, s.p_psi_over_lq
    # held inputs, scaled once per step
    aw = t_ext * s.inv_j
    aq = u_q * s.inv_lq
    ad = u_d * s.inv_ld
    # the four stages, (22) written out (no function calls: this is the hot path)
    k1w = b * i_q - kbj * omega_r - aw
    k1q = aq - rq * i_q - omega_r * (cq * i_d + ce)
    k1d = ad - rd * i_d + cd * omega_r * i_q
    w2 = omega_r + k1w
    q2 = i_q + k1q
    d2 = i_d + k1d
    k2w = b * q2 - kbj * w2 - aw
    k2q = aq - rq * q2 - w2 * (cq * d2 + ce)
    k2d = ad - rd * d2 + cd * w2 * q2
    w3 = omega_r + k2w
    q3 = i_q + k2q
    d3 = i_d + k2d
    k3w = b * q3 - kbj * w3 - aw
    k3q = aq - rq * q3 - w3 * (cq * d3 + ce)
    k3d = ad - rd * d3 + cd * w3 * q3
    w4 = omega_r + 2.0 * k3w
    q4 = i_q + 2.0 * k3q
    d4 = i_d + 2.0 * k3d
    k4w = b * q4 - kbj * w4 - aw
    k4q = aq - rq * q4 - w4 * (cq * d4 + ce)
    k4d = ad - rd * d4 + cd * w4 * q4
    theta_new = theta + h / 6.0 * (omega_r + 2.0 * (w2 + w3) + w4)
    omega_new = omega_r + (k1w + 2.0 * (k2w + k3w) + k4w) / 3.0
    i_q_new = i_q + (k1q + 2.0 * (k2q + k3q) + k4q) / 3.0
    i_d_new = i_d + (k1d + 2.0 * (k2d + k3d) + k4d) / 3.0
    return theta_new, omega_new, i_d_new, i_q_new
