"""Compiled kernels of the closed-loop batch simulator (:mod:`ptos_servo.closedloop.batch_loop`).

numba-compiled loops over samples and scenarios; every scenario is the *same* law as the
scalar code it mirrors, written out on floats:

* controller: :meth:`ptos_servo.core.controller.PtosController.step` -- PTOS (11) with f_p of
  (4), the speed stage (21) with the hand-over e_h and the one-sample-ahead entry check, the
  current-lag model (tau_i: the known term G_q q of the observer, the lag-compensated speed z),
  the current-deficit model of the speed stage (kappa_i: the superposed estimates of an observer
  told u - delta, the gain b / (1 + kappa_i b) in (21) and the entry prediction),
  the observer recursion of :mod:`ptos_servo.core.observer` w+ = F w + G u[k-1] + G_d u[k-2] + H dy
  (F, G, H as that module computes them; G_d, the delayed-input column G1);
* double integrator: :class:`ptos_sim.double_integrator.DoubleIntegrator`, exact between
  samples for a held u and constant d, the command acting ``delay`` s after the sample;
* PMSM: the tick of :func:`ptos_sim.current_loop.run_ticks` (PID at f_s, SVPWM limit with d
  priority, conditional anti-windup, optional decoupling; restated, as run_ticks takes a
  Python torque function) and :func:`ptos_sim.motor.motor_step` (RK4; that very function,
  compiled), the new i_q* taking effect ``delay_ticks`` ticks after the sample.

Layout: one scenario per iteration of the outer (``numba.prange``, parallel over the cores)
loop, the time loop inside with the scenario's state in locals -- measured faster here than
the scenario loop innermost (state vectors in memory, re-read every tick). Records
rec[channel, scenario, sample] when ``rec`` has channels; the step-response metrics are
accumulated online in met[scenario, M_*] either way (the tuner needs only those).

Column indices of the parameter tables are the ``C_*``, ``O_*``, ``P_*`` constants; the
Python side (:mod:`ptos_servo.closedloop.batch_loop`) fills them from the scalar classes.
Units: SI (rad, rad/s, A, V, N·m, s).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ptos_servo.core.metrics import BAND
from ptos_servo.core.modes import Mode
from ptos_sim.motor import MotorCoefficients, motor_step

# controller table columns (C_K_P: k_p (1 + kappa_i b), C_BT: b (T + tau)/(1 + kappa_i b), the speed
# stage's gain and prediction horizon on the drive's gain, :func:`deficit_terms`; C_V_MAX: the
# speed regulated to, :func:`speed_target`; both in ptos_servo.core.speed_stage)
C_K2, C_LIN, C_TWO_B_ALPHA_U, C_J_P, C_Y_L, C_U_MAX, C_V_MAX, C_K_P, C_E_H, C_LIMITED, C_BT = range(11)
# current-lag model (tau_i > 0): flag, a = exp(-T/tau_i), b tau_i, E_y, G_q
C_LAGGED, C_LAG_A, C_B_TAU_I, C_LAG_EY, C_LAG_G0, C_LAG_G1 = range(11, 17)
# current-deficit model (kappa_i > 0): flag, kappa_i b, 1 + kappa_i b, tau_i (1 - a)/T (the
# modelled current's mean over a sample)
C_DEFICIT, C_KB, C_ONE_KB, C_LAG_MEAN = range(17, 21)
N_CTRL = 21
# observer table columns: F (row-major), G, H, G_d (delayed input)
O_F00, O_F01, O_F10, O_F11, O_G0, O_G1, O_H0, O_H1, O_GD0, O_GD1 = range(10)
N_OBS = 10
# double-integrator plant columns: b, d [A], encoder quantum [rad] (0: exact), delay [s]
D_B, D_D, D_QUANTUM, D_DELAY = range(4)
N_DI = 4
# PMSM columns: MotorCoefficients pre-scaled by h/2 (10), LoopCoefficients (12), load [N·m],
# Coulomb [N·m], encoder resolution [rad], delay ticks
P_MOTOR = 0
P_LOOP = 10
P_LOAD, P_COULOMB, P_RES, P_DELAY_TICKS = 22, 23, 24, 25
N_PMSM = 26

# recorded channels
R_Y, R_YMEAS, R_V, R_U, R_VHAT, R_DHAT, R_MODE = range(7)
N_REC = 7

# the modes as the float channel R_MODE records them (plain constants for numba)
MODE_PTOS, MODE_SR, MODE_HOLD = float(Mode.PTOS), float(Mode.SPEED_REGULATION), float(Mode.HOLD)

# online metrics per scenario: last sample outside the band, |error| there and at the next
# sample, a pending flag, the largest excursion past the target, peak |v|, tail max |error|
M_LAST_OUT, M_ERR_OUT, M_ERR_IN, M_PENDING, M_BEYOND, M_PEAK, M_TAIL_ERR = range(7)
N_MET = 7

_JIT = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}


#: ptos_sim.motor.motor_step itself, compiled (the RK4 step of (22) is not restated here).
_motor_step = numba.njit(inline="always", **_JIT)(motor_step)


@numba.njit(inline="always", **_JIT)
def _ptos_law(c, e, abs_e, v_hat, d_hat):
    """(11) with f_p of (4): (u before saturation, mode)."""
    if abs_e <= c[C_Y_L]:
        return c[C_K2] * (c[C_LIN] * e - v_hat) - d_hat, MODE_HOLD
    if e > 0.0:
        f_p = math.sqrt(c[C_TWO_B_ALPHA_U] * e) - c[C_J_P]
    else:
        f_p = c[C_J_P] - math.sqrt(-c[C_TWO_B_ALPHA_U] * e)
    return c[C_K2] * (f_p - v_hat) - d_hat, MODE_PTOS


@numba.njit(inline="always", **_JIT)
def _clip(u, u_max):
    return u_max if u > u_max else (-u_max if u < -u_max else u)


@numba.njit(inline="always", **_JIT)
def _control(c, o, cs, y, r):
    """One controller sample; cs = [v_hat, d_hat, y_prev, u_prev, u_prev2, sigma, i_hat, s_v, s_d,
    delta] (updated in place). Returns (u_sat, mode). Mirrors PtosController.step line by line."""
    v0 = cs[0]
    d0 = cs[1]
    u_prev = cs[3]
    dy = y - cs[2]
    v_hat = o[O_F00] * v0 + o[O_F01] * d0 + o[O_G0] * u_prev + o[O_H0] * dy + o[O_GD0] * cs[4]
    d_hat = o[O_F10] * v0 + o[O_F11] * d0 + o[O_G1] * u_prev + o[O_H1] * dy + o[O_GD1] * cs[4]
    if c[C_LAGGED] != 0.0:
        q = cs[6] - u_prev
        v_hat += c[C_LAG_G0] * q
        d_hat += c[C_LAG_G1] * q
        cs[6] = u_prev + c[C_LAG_A] * q
    v_s = v_hat
    d_s = d_hat
    if c[C_DEFICIT] != 0.0:  # PtosController._deficit_corrected
        s_v = cs[7]
        s_d = cs[8]
        delta = cs[9]
        cs[7] = o[O_F00] * s_v + o[O_F01] * s_d - (o[O_G0] + o[O_GD0]) * delta
        cs[8] = o[O_F10] * s_v + o[O_F11] * s_d - (o[O_G1] + o[O_GD1]) * delta
        v_s = v_hat + cs[7]
        d_s = d_hat + cs[8]
    z = v_s + c[C_B_TAU_I] * (cs[6] - cs[9] + d_s) if c[C_LAGGED] != 0.0 else v_s
    cs[0] = v_hat
    cs[1] = d_hat
    cs[2] = y
    e = r - y
    abs_e = e if e >= 0.0 else -e
    u_max = c[C_U_MAX]
    sigma = 0.0
    have_law = False
    u_law = 0.0
    mode = MODE_PTOS
    if c[C_LIMITED] != 0.0:
        sigma = cs[5]
        direction = 1.0 if e > 0.0 else -1.0
        if sigma != 0.0 and (sigma != direction or abs_e <= c[C_E_H]):
            sigma = 0.0
        elif sigma == 0.0 and abs_e > c[C_E_H]:
            v_held = z + c[C_BT] * (u_prev + d_s)
            if v_held * direction >= c[C_V_MAX]:
                sigma = direction
            else:
                u_law, mode = _ptos_law(c, e, abs_e, v_hat, d_hat)
                have_law = True
                if (z + c[C_BT] * (_clip(u_law, u_max) + d_s)) * direction >= c[C_V_MAX]:
                    sigma = direction
        cs[5] = sigma
    if sigma != 0.0:
        mode = MODE_SR
        u = c[C_K_P] * (sigma * c[C_V_MAX] - z) - d_s
    elif have_law:
        u = u_law
    else:
        u, mode = _ptos_law(c, e, abs_e, v_hat, d_hat)
    u_sat = _clip(u, u_max)
    if c[C_DEFICIT] != 0.0:  # PtosController._next_deficit
        i_mean = u_sat + (cs[6] - u_sat) * c[C_LAG_MEAN]
        cs[9] = c[C_KB] * (i_mean + d_s) / c[C_ONE_KB]
    cs[4] = u_prev
    cs[3] = u_sat
    return u_sat, mode


@numba.njit(inline="always", **_JIT)
def _observe(rec, m, j, k, t_k, target, tol, tail_start, y, y_meas, v, u, cs, mode):
    """Record sample k of scenario j (``rec`` has no channels when only metrics are wanted)
    and update the online metrics ``m`` of the scenario (the M_* columns)."""
    if rec.shape[0] > 0:
        rec[R_Y, j, k] = y
        rec[R_YMEAS, j, k] = y_meas
        rec[R_V, j, k] = v
        rec[R_U, j, k] = u
        rec[R_VHAT, j, k] = cs[0]
        rec[R_DHAT, j, k] = cs[1]
        rec[R_MODE, j, k] = mode
    err = y - target
    abs_err = err if err >= 0.0 else -err
    if abs_err > tol:
        m[M_LAST_OUT] = k
        m[M_ERR_OUT] = abs_err
        m[M_PENDING] = 1.0
    elif m[M_PENDING] != 0.0:
        m[M_ERR_IN] = abs_err
        m[M_PENDING] = 0.0
    beyond = err if target > 0.0 else -err
    if beyond > m[M_BEYOND]:
        m[M_BEYOND] = beyond
    speed = v if v >= 0.0 else -v
    if speed > m[M_PEAK]:
        m[M_PEAK] = speed
    if t_k >= tail_start and abs_err > m[M_TAIL_ERR]:
        m[M_TAIL_ERR] = abs_err


@numba.njit(parallel=True, **_JIT)
def run_double_integrator(ctrl, obs, plant, target, noise, T, n, tail_start, rec, met):
    """Closed loop on the double integrator for n samples; fills rec[channel, j, k], met[j]."""
    for j in numba.prange(target.shape[0]):
        c = ctrl[j]
        o = obs[j]
        b = plant[j, D_B]
        d = plant[j, D_D]
        q = plant[j, D_QUANTUM]
        tau = plant[j, D_DELAY]
        r = target[j]
        tol = BAND * (r if r > 0.0 else -r)
        noisy = noise.shape[1] > 0
        m = met[j]
        m[M_LAST_OUT] = -1.0
        cs = np.zeros(10)
        y = 0.0
        v = 0.0
        for k in range(n):
            y_noisy = y + noise[j, k] if noisy else y
            y_meas = math.floor(y_noisy / q + 1e-9) * q if q > 0.0 else y_noisy
            if k == 0:
                cs[2] = y_meas
            u, mode = _control(c, o, cs, y_meas, r)
            _observe(rec, m, j, k, k * T, r, tol, tail_start, y, y_meas, v, u, cs, mode)
            h = T
            if tau > 0.0:
                acc = b * (cs[4] + d)
                dv = acc * tau
                y += (v + 0.5 * dv) * tau
                v += dv
                h = T - tau
            acc = b * (u + d)
            dv = acc * h
            y += (v + 0.5 * dv) * h
            v += dv
    return met


@numba.njit(parallel=True, **_JIT)
def run_pmsm(ctrl, obs, plant, target, noise, ticks, h, T, n, tail_start, rec, met):
    """Closed loop on the PMSM with its current loops, ``ticks`` periods h per sample T."""
    for j in numba.prange(target.shape[0]):
        c = ctrl[j]
        o = obs[j]
        p = plant[j]
        res = p[P_RES]
        delay_ticks = p[P_DELAY_TICKS]
        r = target[j]
        tol = BAND * (r if r > 0.0 else -r)
        noisy = noise.shape[1] > 0
        m = met[j]
        m[M_LAST_OUT] = -1.0
        cs = np.zeros(10)
        x = np.zeros(10)  # theta, w, i_d, i_q, s_d, s_q, e_d, e_q, u_d, u_q
        for k in range(n):
            theta = x[0] + noise[j, k] if noisy else x[0]
            y_meas = math.floor(theta / res) * res
            if k == 0:
                cs[2] = y_meas
            u_old = cs[3]
            u, mode = _control(c, o, cs, y_meas, r)
            _observe(rec, m, j, k, k * T, r, tol, tail_start, x[0], y_meas, x[1], u, cs, mode)
            for tick in range(ticks):
                _tick(x, p, u_old if tick < delay_ticks else u, h)
    return met


@numba.njit(inline="always", **_JIT)
def _tick(x, p, iq_ref, h):
    """One current-loop period: run_ticks' body with n = 1, substeps = 1."""
    theta, w, i_d, i_q = x[0], x[1], x[2], x[3]
    s_d, s_q, e_d1, e_q1 = x[4], x[5], x[6], x[7]
    lo = P_LOOP
    kp_q, ki_q, kd_q = p[lo], p[lo + 1], p[lo + 2]
    kp_d, ki_d, kd_d = p[lo + 3], p[lo + 4], p[lo + 5]
    u_lim, aw, dec = p[lo + 6], p[lo + 7], p[lo + 8]
    p_ld, p_lq, p_psi = p[lo + 9], p[lo + 10], p[lo + 11]
    sign_w = 1.0 if w > 0.0 else (-1.0 if w < 0.0 else 0.0)
    t_ext = p[P_LOAD] + p[P_COULOMB] * sign_w
    e_q = iq_ref - i_q
    e_d = -i_d
    s_q1 = s_q + e_q
    s_d1 = s_d + e_d
    v_q = kp_q * e_q + ki_q * s_q1 + kd_q * (e_q - e_q1)
    v_d = kp_d * e_d + ki_d * s_d1 + kd_d * (e_d - e_d1)
    if dec != 0.0:
        v_q = v_q + dec * w * (p_ld * i_d + p_psi)
        v_d = v_d - dec * w * p_lq * i_q
    u_d, u_q = v_d, v_q
    s_q, s_d = s_q1, s_d1
    if v_d * v_d + v_q * v_q > u_lim * u_lim:
        u_d = _clip(v_d, u_lim)
        u_q = _clip(v_q, (u_lim * u_lim - u_d * u_d) ** 0.5)
        if aw != 0.0:
            if u_q != v_q and e_q * v_q > 0.0:
                s_q = s_q1 - aw * e_q
            if u_d != v_d and e_d * v_d > 0.0:
                s_d = s_d1 - aw * e_d
    mo = P_MOTOR
    coefficients = MotorCoefficients(p[mo], p[mo + 1], p[mo + 2], p[mo + 3], p[mo + 4],
                                     p[mo + 5], p[mo + 6], p[mo + 7], p[mo + 8], p[mo + 9])
    x[0], x[1], x[2], x[3] = _motor_step(theta, w, i_d, i_q, u_d, u_q, t_ext, coefficients, h)
    x[4], x[5], x[6], x[7] = s_d, s_q, e_d, e_q
    x[8], x[9] = u_d, u_q

