"""The sampled plant (1) and the extended state observer's matrices, on plain floats.

The design half of :mod:`ptos_servo.core.observer` (whose docstring states the equations):
the exact ZOH model with an input delay (:func:`delayed_zoh_model`), the two observer
variants' (F, G0, G1, H) (:data:`DESIGNS`, :func:`observer_arrays`), the gain L(dt) of the
Butterworth pair (23) at any interval (:func:`sampled_gain`), and the speed loop's
quantisation margin (:func:`quantization_margin`) that :class:`~ptos_servo.core.params.PtosParams`
validates v_max against. Takes numbers, not parameter sets, so the parameters can use it.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from scipy.linalg import expm

from ptos_servo.errors import ParameterError

#: Samples of the impulse response summed by :func:`quantization_margin` (4 s at T = 2 ms:
#: the loop's modes, ~110 rad/s, have decayed by e^-300).
MARGIN_SAMPLES = 2000

Matrices = tuple[tuple[float, float, float, float], tuple[float, float], tuple[float, float],
                 tuple[float, float]]


def butterworth_poles(omega_o: float) -> tuple[complex, complex]:
    """The continuous Butterworth pair of radius omega_o [rad/s]: omega_o (-1 +- j)/sqrt(2)."""
    s = omega_o * complex(-1.0, 1.0) / math.sqrt(2.0)
    return s, s.conjugate()


#: Longest input delay, in sample periods: a synchronous fieldbus command acts at the next
#: SYNC (one period after its sample), a late one at the SYNC after (two).
MAX_DELAY_PERIODS = 2

#: Relative slack of :func:`delay_split` (a delay within 1e-12 T of a whole period is one).
DELAY_SPLIT_SLACK = 1e-12


def delay_split(T: float, input_delay: float) -> tuple[int, float]:
    """(m, f): input_delay = m T + f [s] with m whole periods and the fraction 0 <= f < T [s]
    (a delay within DELAY_SPLIT_SLACK T of a whole period counts as whole; for
    input_delay < T: (0, input_delay) exactly)."""
    m = int(math.floor(input_delay / T + DELAY_SPLIT_SLACK))
    return m, min(max(input_delay - m * T, 0.0), T)


class DelayedModel(NamedTuple):
    """The sampled plant with the command acting ``input_delay`` tau = m T + f after its
    sample, and the observer gain (SI units; state x = [y, v, d] in rad, rad/s, A)::

        x[k+1] = A x[k] + B0 u[k-m] + B1 u[k-m-1]

    A = [[1, T, bT^2/2], [0, 1, bT], [0, 0, 1]], B0 = [b h^2/2, b h, 0] (u[k-m] acts for the
    last h = T - f of the sample), B1 = [b f (T - f/2), b f, 0] (u[k-m-1] for the first f);
    B1 = 0 for f = 0. L = [l1, l2] places the poles of A22 - L A12 at z = exp(s T).
    """

    A: np.ndarray
    B0: np.ndarray
    B1: np.ndarray
    L: np.ndarray
    whole: int = 0  # m, the whole periods of the delay


def delayed_zoh_model(b: float, T: float, omega_o: float, input_delay: float = 0.0) -> DelayedModel:
    """:class:`DelayedModel` for plant gain b [rad/(s^2 A)], period T [s], observer radius
    omega_o [rad/s] and input delay 0 <= input_delay <= MAX_DELAY_PERIODS T [s] (exact
    discretisation)."""
    if not 0.0 <= input_delay <= MAX_DELAY_PERIODS * T:
        raise ParameterError(f"input_delay = {input_delay!r}: allowed range is "
                             f"[0, {MAX_DELAY_PERIODS * T}] ({MAX_DELAY_PERIODS} T)")
    m, tau = delay_split(T, float(input_delay))
    h = T - tau
    a = np.array([[1.0, T, b * T * T / 2.0], [0.0, 1.0, b * T], [0.0, 0.0, 1.0]])
    b0 = np.array([b * h * h / 2.0, b * h, 0.0])
    b1 = np.array([b * tau * (T - tau / 2.0), b * tau, 0.0])
    # det(zI - A22 + L A12) = z^2 + (l1 T + l2 bT^2/2 - 2) z + (1 - l1 T + l2 bT^2/2), matched
    # to (z - z1)(z - z2) of the Butterworth pair: :func:`sampled_gain`
    gain = np.array(sampled_gain(b, T, omega_o))
    return DelayedModel(a, b0, b1, gain, m)


def flight_gains(b: float, T: float, input_delay: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(c_y, c_v): the motion (Y [rad], V [rad/s]) the commands in flight u[k-1-j]
    (j = 0 .. m) add on y'' = b u over the next W = m T from rest (input_delay = m T + f;
    empty for m = 0): Y = sum c_y[j] u[k-1-j], V = sum c_v[j] u[k-1-j]. u[k-1-j] acts over
    [s_j, s_j + h_j) of that window -- u[k-1-m] over [0, f), u[k-1-j] for j < m from
    f + (m-1-j) T for T, the last one (j = 0) cut at W -- so c_v[j] = b h_j and
    c_y[j] = b h_j (W - s_j - h_j/2) (its speed gain, then carried to the window's end)."""
    m, f = delay_split(T, input_delay)
    if m == 0:
        return (), ()
    window = m * T
    c_y, c_v = [], []
    for j in range(m + 1):
        start = 0.0 if j == m else f + (m - 1 - j) * T
        end = f if j == m else min(start + T, window)
        h = end - start
        c_v.append(b * h)
        c_y.append(b * h * (window - start - 0.5 * h))
    return tuple(c_y), tuple(c_v)


def zoh_design(b: float, T: float, omega_o: float, input_delay: float = 0.0) -> Matrices:
    """(F, G0, G1, H) of the observer designed on the exact ZOH model (with the input delay),
    poles z = exp(s T): F = A22 - L A12, G0 = B0_w - L B0_y, G1 = B1_w - L B1_y, H = L."""
    model = delayed_zoh_model(b, T, omega_o, input_delay)
    a12, a22 = model.A[0, 1:], model.A[1:, 1:]
    gain = model.L
    f = a22 - np.outer(gain, a12)
    g0 = model.B0[1:] - gain * model.B0[0]
    g1 = model.B1[1:] - gain * model.B1[0]
    return _as_floats(f, g0, g1, gain)


def paper_design(b: float, T: float, omega_o: float, input_delay: float = 0.0) -> Matrices:
    """(F, G, 0, H) of the paper's continuous observer (10)/(23), ZOH-discretised in y and u
    (no input delay: ``input_delay`` must be 0)."""
    if input_delay != 0.0:
        raise ParameterError("the paper's observer variant has no input-delay model")
    gain = np.array([-math.sqrt(2.0) * omega_o, -(omega_o**2) / b])
    m = np.array([[-math.sqrt(2.0) * omega_o, b], [-(omega_o**2) / b, 0.0]])
    augmented = np.zeros((3, 3))
    augmented[:2, :2] = m
    augmented[:2, 2] = [b, 0.0]
    phi = expm(augmented * T)
    return _as_floats(phi[:2, :2], phi[:2, 2], np.zeros(2), -gain)


def _as_floats(f: np.ndarray, g0: np.ndarray, g1: np.ndarray, h: np.ndarray) -> Matrices:
    return (
        (float(f[0, 0]), float(f[0, 1]), float(f[1, 0]), float(f[1, 1])),
        (float(g0[0]), float(g0[1])),
        (float(g1[0]), float(g1[1])),
        (float(h[0]), float(h[1])),
    )


#: The observer variants' designs, by ``PtosParams.observer``.
DESIGNS = {"zoh": zoh_design, "paper": paper_design}


def sampled_gain(b: float, dt: float, omega_o: float) -> tuple[float, float]:
    """L = [l1, l2] of the ZOH observer at interval dt [s]: the poles of A22 - L A12 at
    z = exp(s dt), s = omega_o (-1 +- j)/sqrt(2) (the closed form of :func:`delayed_zoh_model`)."""
    sigma = omega_o * dt / math.sqrt(2.0)
    radius = math.exp(-sigma)
    l_sum = 2.0 - 2.0 * radius * math.cos(sigma)  # c1 + 2, c1 = -(z1 + z2)
    l_diff = 1.0 - radius * radius  # 1 - c0, c0 = z1 z2
    return (l_sum + l_diff) / (2.0 * dt), (l_sum - l_diff) / (b * dt * dt)

def observer_arrays(variant: str, b: float, T: float, omega_o: float,
                    input_delay: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(F, G0, G1, H) of w_hat[k] = F w_hat[k-1] + G0 u[k-1-m] + G1 u[k-2-m] + H (y[k] - y[k-1])
    of the observer ``variant`` (``"zoh"`` or ``"paper"``), as arrays (input_delay = m T + f;
    G1 = 0 when f = 0)."""
    (f00, f01, f10, f11), g0, g1, h = DESIGNS[variant](b, T, omega_o, input_delay)
    return np.array([[f00, f01], [f10, f11]]), np.array(g0), np.array(g1), np.array(h)


@lru_cache(maxsize=256)
def quantization_margin(q: float, k_p: float, variant: str, b: float, T: float, omega_o: float,
                        input_delay: float = 0.0) -> float:
    """Delta_q [rad/s]: the worst-case excursion of the true speed caused by an encoder of
    resolution q [rad] in the speed loop (21) (0 for q = 0).

    The encoder reads y_m = y - n with n in [0, q) (a floor); n's mean q/2 moves no speed
    (the observer (9)-(10) sees position differences), so |n - q/2| <= q/2 and the speed's
    deviation is at most q/2 times the l1 norm of h, the impulse response from n to the true
    speed v of the speed loop u = k_p (v_m - v_hat) - d_hat [k_p in A s/rad], on the nominal
    sampled plant (1) (gain b [rad/(s^2 A)], period T [s], input delay m T + f [s]) with the
    observer ``variant`` of radius omega_o [rad/s] and, for m >= 1, the controller's predictor
    of the commands in flight (v_hat -> v_hat + b m T d_hat + V), exact over each sample.
    0.069 rad/s for the paper's gains and the rig's 10 000 counts/rev (sum |h| = 227 rad/s
    per rad).
    """
    if q <= 0.0:
        return 0.0
    f, g0, g1, h = observer_arrays(variant, b, T, omega_o, input_delay)
    model = delayed_zoh_model(b, T, omega_o, input_delay)
    a, b0, b1, m = model.A, model.B0, model.B1, model.whole
    c_v = flight_gains(b, T, input_delay)[1]
    lead_d = b * m * T  # the predictor's b m T on d_hat
    x = [0.0, 0.0]  # plant deviation [y, v] (d = 0)
    v_hat = d_hat = 0.0
    y_prev_meas = 0.0
    past = [0.0] * (m + 2)  # past[j] = u[k-1-j]
    total = 0.0
    for k in range(MARGIN_SAMPLES):
        y_meas = x[0] - (1.0 if k == 0 else 0.0)  # a unit impulse of n at the first sample
        dy = y_meas - y_prev_meas
        u_prev, u_older = past[m], past[m + 1]  # the commands acting over the last sample
        v_hat, d_hat = (f[0, 0] * v_hat + f[0, 1] * d_hat + g0[0] * u_prev + g1[0] * u_older + h[0] * dy,
                        f[1, 0] * v_hat + f[1, 1] * d_hat + g0[1] * u_prev + g1[1] * u_older + h[1] * dy)
        y_prev_meas = y_meas
        v_law = v_hat
        if m:  # the law on the speed predicted m T ahead
            v_law = v_hat + lead_d * d_hat + sum(c * u for c, u in zip(c_v, past))
        u = -k_p * v_law - d_hat
        inputs = [u, *past]  # inputs[j] = u[k-j]; the plant feels u[k-m] and u[k-m-1]
        x = [x[0] + a[0, 1] * x[1] + b0[0] * inputs[m] + b1[0] * inputs[m + 1],
             x[1] + b0[1] * inputs[m] + b1[1] * inputs[m + 1]]
        past = inputs[:-1]
        total += abs(x[1])
    return 0.5 * q * total
