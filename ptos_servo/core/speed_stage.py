"""Constants of the speed-regulation stage (21) that the drive's properties set (SI units).

Used by :class:`ptos_servo.core.controller.PtosController` and the batch kernels
(:mod:`ptos_servo.closedloop.batch_loop`); the law itself and its docstring (equations) are in
:mod:`ptos_servo.core.controller`.

* :func:`deficit_terms`: the current-deficit model kappa_i of a PI current loop without
  back-EMF feed-forward (the drive's gain b / (1 + kappa_i b) while it accelerates).
* :func:`speed_target`: the speed (21) regulates to, v_m - Delta_q, Delta_q the largest
  excursion of the true speed that the encoder's quantisation (resolution
  q = ``encoder_resolution``) can cause in the speed loop
  (``PtosParams.quantization_margin``, :func:`ptos_servo.core.sampled.quantization_margin`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ptos_servo.core.params import PtosParams
from ptos_servo.core.sampled import delay_split

class DeficitTerms(NamedTuple):
    """Constants of the speed stage's current-deficit model (kappa_i; controller docstring)."""

    kb: float  # kappa_i b, dimensionless (0: no deficit model)
    one_kb: float  # 1 + kappa_i b
    bT_s: float  # the entry prediction's b (T + f) / (1 + kappa_i b), f the delay's fraction [rad/s per A]
    k_p_s: float  # the gain of (21) on the drive's gain b / (1 + kappa_i b): k_p (1 + kappa_i b) [A s/rad]
    lag_mean: float  # tau_i (1 - a) / T: the modelled current's mean over a sample is u + (i_hat - u) lag_mean


def deficit_terms(params: PtosParams) -> DeficitTerms:
    """:class:`DeficitTerms` of ``params`` (kappa_i = 0: kb = 0 and the paper's bT, k_p)."""
    kb = params.kappa_i * params.b
    one_kb = 1.0 + kb
    lag_mean = 0.0
    if params.tau_i > 0.0:  # i(t) = u + (i_hat - u) e^{-t/tau_i}: its mean over T
        lag_mean = params.tau_i * (1.0 - math.exp(-params.T / params.tau_i)) / params.T
    frac = delay_split(params.T, params.input_delay)[1]  # from the predicted state: T + f
    return DeficitTerms(kb, one_kb, params.b * (params.T + frac) / one_kb,
                        params.k_p * one_kb, lag_mean)


def speed_target(params: PtosParams) -> float:
    """The speed v_m - Delta_q [rad/s] the speed stage regulates to and hands over at
    (``math.inf`` without a speed limit; v_m with an exact encoder)."""
    margin = params.quantization_margin
    return params.v_max - margin if margin > 0.0 else params.v_max
