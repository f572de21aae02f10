"""Constants of the speed-regulation stage (21) that the drive's properties set (SI units).

Used by :class:`ptos_servo.core.controller.PtosController` and the batch kernels
(:mod:`ptos_servo.closedloop.batch_loop`); the law itself and its docstring (equations) are in
:mod:`ptos_servo.core.controller`.

* :func:`deficit_terms`: the current-deficit model kappa_i of a PI current loop without
  back-EMF feed-forward (the drive's gain b / (1 + kappa_i b) while it accelerates).
* :func:`quantization_margin` and :func:`speed_target`: the speed (21) regulates to,
  v_m - Delta_q, Delta_q the largest excursion of the true speed that the encoder's
  quantisation (resolution q = ``encoder_resolution``) can cause in the speed loop.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

from ptos_servo.core.params import PtosParams

#: Samples of the impulse response summed by :func:`quantization_margin` (4 s at T = 2 ms:
#: the loop's modes, ~110 rad/s, have decayed by e^-300).
MARGIN_SAMPLES = 2000


class DeficitTerms(NamedTuple):
    """Constants of the speed stage's current-deficit model (kappa_i; controller docstring)."""

    kb: float  # kappa_i b, dimensionless (0: no deficit model)
    one_kb: float  # 1 + kappa_i b
    bT_s: float  # the entry prediction's b (T + tau) / (1 + kappa_i b) [rad/s per A]
    k_p_s: float  # the gain of (21) on the drive's gain b / (1 + kappa_i b): k_p (1 + kappa_i b) [A s/rad]
    lag_mean: float  # tau_i (1 - a) / T: the modelled current's mean over a sample is u + (i_hat - u) lag_mean


def deficit_terms(params: PtosParams) -> DeficitTerms:
    """:class:`DeficitTerms` of ``params`` (kappa_i = 0: kb = 0 and the paper's bT, k_p)."""
    kb = params.kappa_i * params.b
    one_kb = 1.0 + kb
    lag_mean = 0.0
    if params.tau_i > 0.0:  # i(t) = u + (i_hat - u) e^{-t/tau_i}: its mean over T
        lag_mean = params.tau_i * (1.0 - math.exp(-params.T / params.tau_i)) / params.T
    return DeficitTerms(kb, one_kb, params.b * (params.T + params.input_delay) / one_kb,
                        params.k_p * one_kb, lag_mean)


@lru_cache(maxsize=256)
def quantization_margin(params: PtosParams) -> float:
    """Delta_q [rad/s]: the worst-case excursion of the true speed caused by the encoder's
    quantisation in the speed loop, (q/2) sum_k |h_k| (0 for q = ``encoder_resolution`` = 0
    or without a speed limit).

    The encoder reads y_m = y - n with n in [0, q) (a floor); n's mean q/2 moves no speed
    (the observer (9)-(10) sees position differences), so |n - q/2| <= q/2 and the speed's
    deviation is at most q/2 times the l1 norm of h, the impulse response from n to the true
    speed v of the speed loop (21), u = k_p (v_m - v_hat) - d_hat, on the nominal sampled
    plant (1) with the controller's observer (F, G0, G1, H), exact over each sample. 0.069
    rad/s for the paper's gains and the rig's 10 000 counts/rev (sum |h| = 227 rad/s per rad).
    """
    q = params.encoder_resolution
    if q <= 0.0 or not params.speed_limited:
        return 0.0
    from ptos_servo.core.observer import delayed_observer_matrices, delayed_zoh_model

    f, g0, g1, h = delayed_observer_matrices(params)
    model = delayed_zoh_model(params.b, params.T, params.omega_o, params.input_delay)
    a, b0, b1 = model.A, model.B0, model.B1
    x = [0.0, 0.0]  # plant deviation [y, v] (d = 0)
    v_hat = d_hat = 0.0
    y_prev_meas = 0.0
    u_prev = u_older = 0.0
    total = 0.0
    for k in range(MARGIN_SAMPLES):
        y_meas = x[0] - (1.0 if k == 0 else 0.0)  # a unit impulse of n at the first sample
        dy = y_meas - y_prev_meas
        v_hat, d_hat = (f[0, 0] * v_hat + f[0, 1] * d_hat + g0[0] * u_prev + g1[0] * u_older + h[0] * dy,
                        f[1, 0] * v_hat + f[1, 1] * d_hat + g0[1] * u_prev + g1[1] * u_older + h[1] * dy)
        y_prev_meas = y_meas
        u = -params.k_p * v_hat - d_hat
        x = [x[0] + a[0, 1] * x[1] + b0[0] * u + b1[0] * u_prev,
             x[1] + b0[1] * u + b1[1] * u_prev]
        u_older, u_prev = u_prev, u
        total += abs(x[1])
    return 0.5 * q * total


def speed_target(params: PtosParams) -> float:
    """The speed v_m - Delta_q [rad/s] the speed stage regulates to and hands over at
    (``math.inf`` without a speed limit; v_m with an exact encoder)."""
    margin = quantization_margin(params)
    return params.v_max - margin if margin > 0.0 else params.v_max
