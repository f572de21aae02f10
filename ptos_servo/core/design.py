"""Design margins of the PTOS linear zone as a sampled-data loop (pure: numpy, scipy).

Inside the linear zone (|e| <= y_l, no saturation) the robust PTOS law (11) with (4) is

    u_k = k1 (r - y_k) - k2 v_hat_k - d_hat_k                                   [A]

and the loop is linear: the double integrator (1) with the *plant's* gain b_p = rho b
(rho = b_plant / b, the controller's model being b), sampled at T with the command acting an
input delay tau [s] after its sample, the extended state observer of
:mod:`ptos_servo.core.observer` (the controller's design, b) and the law above.

Exact discretisation of the plant with a delay tau = m T + tau_f (m integer, 0 <= tau_f < T):
over [t_k, t_k + T) the command u_{k-m-1} acts for tau_f, then u_{k-m} for T - tau_f, so

    x_{k+1} = Phi x_k + Gamma_new u_{k-m} + Gamma_old u_{k-m-1},   x = [y, v]
    Phi = e^{A T},  Gamma_new = int_0^{T-tau_f} e^{A s} ds B,
    Gamma_old = e^{A (T - tau_f)} int_0^{tau_f} e^{A s} ds B,  A = [[0, 1], [0, 0]], B = [0, b_p]

(each block from the exponential of the augmented matrix M = [[A, B], [0, 0]], which is
nilpotent, M^3 = 0, so e^{M h} = I + M h + M^2 h^2 / 2 exactly -- what scipy.linalg.expm
returns, without its cost). The closed loop
is X_{k+1} = A_cl X_k + B_cl r with the state
X_k = [y_k, v_k, v_hat_{k-1}, d_hat_{k-1}, y_{k-1}, u_{k-1}, ..., u_{k-N}] and
N = max(2, m + 2) past commands, m the larger of the plant's and the controller's whole
periods (the controller's observer uses u_{k-1-m_c} and u_{k-2-m_c}; with m_c >= 1 the law
acts on the state predicted m_c T ahead from the commands in flight u_{k-1} .. u_{k-1-m_c},
:mod:`ptos_servo.core.observer`, y_p = y + m_c T v_hat + b (m_c T)^2/2 d_hat + Y,
v_p = v_hat + b m_c T d_hat + V, u = k1 (r - y_p) - k2 v_p - d_hat).

What :func:`analyse` reports: the closed-loop poles (eigenvalues of A_cl, without the zeros
of the shift register), the interval of rho around 1 over which the spectral radius stays
below 1 (scan on a logarithmic grid, then bisection), the delay margin (the smallest plant
delay beyond the controller's modelled ``input_delay`` at which the loop loses stability,
and with a modelled delay the shortfall below it that does), and :func:`stability_map` the rho x tau map:
unstable / stable with overshoot > 2 % of a step inside the linear zone / fine.

Hand-checkable special cases (used by the tests): with the true state fed back instead of
the observer's estimate (``observer=False``) and tau = 0 the characteristic polynomial is
z^2 - (2 - rho b (k2 T + k1 T^2/2)) z + 1 - rho b k2 T + rho b k1 T^2/2, whose Jury test gives
stability for 0 < rho < 2 / (b k2 T) (when k2 > k1 T / 2); and as T -> 0 the delay margin
tends to the continuous one, phase margin atan(k2 w_c / k1) over the crossover w_c of
b (k1 + k2 s) / s^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ptos_servo.core.observer import delayed_observer_matrices
from ptos_servo.core.params import PtosParams
from ptos_servo.core.sampled import butterworth_poles, delay_split, flight_gains
from ptos_servo.errors import ParameterError

#: Spectral radius at or above which the loop counts as unstable.
STABILITY_RADIUS = 1.0 - 1e-9

#: Overshoot above which a stable point of the stability map is marked "overshoot" [%].
OVERSHOOT_LIMIT = 2.0

#: Stability-map classes.
UNSTABLE, OVERSHOOT, FINE = 0, 1, 2


def plant_zoh(b_plant: float, T: float, input_delay: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """(Phi, Gamma_new, Gamma_old, m) of the double integrator with gain ``b_plant``
    [rad/(s^2 A)] sampled at T [s] with the input acting ``input_delay`` [s] late (module
    docstring): x+ = Phi x + Gamma_new u_{k-m} + Gamma_old u_{k-m-1}."""
    if not input_delay >= 0.0 or not math.isfinite(input_delay):
        raise ParameterError(f"input_delay = {input_delay!r}: allowed range is [0, inf)")
    m = int(math.floor(input_delay / T + 1e-12))
    frac = min(max(input_delay - m * T, 0.0), T)
    aug = np.zeros((3, 3))
    aug[0, 1] = 1.0
    aug[1, 2] = b_plant

    aug2 = aug @ aug

    def hold(h: float) -> tuple[np.ndarray, np.ndarray]:
        e = np.eye(3) + aug * h + aug2 * (0.5 * h * h)
        return e[:2, :2], e[:2, 2]

    phi, _ = hold(T)
    phi_late, gamma_new = hold(T - frac)
    _, gamma_frac = hold(frac)
    return phi, gamma_new, phi_late @ gamma_frac, m


@dataclass(frozen=True)
class LinearLoop:
    """The closed linear-zone loop X+ = A X + B r (module docstring); y_k = X_k[0] [rad]."""

    A: np.ndarray
    B: np.ndarray
    history: int  # N, the number of past commands in the state

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.A))))

    @property
    def stable(self) -> bool:
        return self.spectral_radius < STABILITY_RADIUS

    def poles(self, tol: float = 1e-9) -> np.ndarray:
        """Eigenvalues of A without those at z = 0 (the shift register), sorted by |z|."""
        z = np.linalg.eigvals(self.A)
        z = z[np.abs(z) > tol]
        return z[np.argsort(-np.abs(z), kind="stable")]


def history_for(T: float, input_delay: float) -> int:
    """N = max(2, m + 2) past commands a delay needs (module docstring)."""
    return max(2, int(math.floor(input_delay / T + 1e-12)) + 2)


def linear_loop(params: PtosParams, b_ratio: float = 1.0, input_delay: float = 0.0, *,
                observer: bool = True, history: int | None = None) -> LinearLoop:
    """The linear-zone loop of ``params`` on a plant with b_p = b_ratio * b and ``input_delay``
    [s]; ``observer=False`` feeds back the true v (and d = 0) instead of the estimates;
    ``history`` fixes N (>= :func:`history_for`) so that loops of several delays stack."""
    if not b_ratio > 0.0 or not math.isfinite(b_ratio):
        raise ParameterError(f"b_ratio = {b_ratio!r}: allowed range is (0, inf)")
    T = params.T
    phi, g_new, g_old, m = plant_zoh(b_ratio * params.b, T, input_delay)
    m_c = delay_split(T, params.input_delay)[0]  # the controller's whole periods
    needed = history_for(T, max(input_delay, params.input_delay))
    N = needed if history is None else history
    if N < needed:
        raise ParameterError(f"history = {history}: a delay of {input_delay} s needs {needed}")
    n = 5 + N

    def unit(i: int) -> np.ndarray:
        row = np.zeros(n + 1)
        row[i] = 1.0
        return row

    y, v, vh_prev, dh_prev, y_prev, r = unit(0), unit(1), unit(2), unit(3), unit(4), unit(n)
    past = [unit(5 + j) for j in range(N)]  # past[j] = u_{k-1-j}
    if observer:
        f, g0, g1, h = delayed_observer_matrices(params)
        new, old = past[m_c], past[m_c + 1]  # u[k-1-m_c], u[k-2-m_c]
        vh = f[0, 0] * vh_prev + f[0, 1] * dh_prev + g0[0] * new + g1[0] * old + h[0] * (y - y_prev)
        dh = f[1, 0] * vh_prev + f[1, 1] * dh_prev + g0[1] * new + g1[1] * old + h[1] * (y - y_prev)
    else:
        vh, dh = v, np.zeros(n + 1)
    y_law, v_law = y, vh
    if m_c:  # the controller's predictor of the commands in flight, m_c T ahead
        c_y, c_v = flight_gains(params.b, T, params.input_delay)
        lead = m_c * T
        y_law = y + lead * vh + (0.5 * params.b * lead * lead) * dh + sum(
            c * p for c, p in zip(c_y, past))
        v_law = vh + (params.b * lead) * dh + sum(c * p for c, p in zip(c_v, past))
    u = params.k1 * (r - y_law) - params.k2 * v_law - dh
    inputs = [u, *past]  # inputs[j] = u_{k-j}
    y_next = phi[0, 0] * y + phi[0, 1] * v + g_new[0] * inputs[m] + g_old[0] * inputs[m + 1]
    v_next = phi[1, 0] * y + phi[1, 1] * v + g_new[1] * inputs[m] + g_old[1] * inputs[m + 1]
    rows = np.vstack([y_next, v_next, vh, dh, y, u, *past[:-1]])
    return LinearLoop(A=rows[:, :n], B=rows[:, n], history=N)


def step_responses(loops: list[LinearLoop], r: float, steps: int) -> np.ndarray:
    """Positions y_0..y_{steps-1} [rad] of each loop (same history) from rest at 0 after a
    set-point step to r [rad]: shape (len(loops), steps)."""
    a = np.stack([lp.A for lp in loops])
    b = np.stack([lp.B for lp in loops]) * r
    x = np.zeros(b.shape)
    out = np.empty((len(loops), steps))
    for k in range(steps):
        out[:, k] = x[:, 0]
        x = np.einsum("gij,gj->gi", a, x) + b
    return out


def _bisect(stable_at: Any, good: float, bad: float, iterations: int = 45) -> float:
    """The boundary between ``good`` (stable) and ``bad`` (unstable) of a monotone test."""
    for _ in range(iterations):
        mid = 0.5 * (good + bad)
        if stable_at(mid):
            good = mid
        else:
            bad = mid
    return 0.5 * (good + bad)


def b_ratio_range(params: PtosParams, input_delay: float = 0.0, *, observer: bool = True,
                  low: float = 1.0 / 64.0, high: float = 64.0, points: int = 49) -> tuple[float | None, float | None]:
    """(rho_low, rho_high): the interval of b_plant / b around 1 with a stable loop; an end
    that reaches the scanned ``[low, high]`` is None (no bound there). (None, None) when
    the nominal loop (rho = 1) is itself unstable is impossible to tell from None: check
    :func:`linear_loop` (rho = 1) first; this raises ParameterError in that case."""
    def ok(rho: float) -> bool:
        return linear_loop(params, rho, input_delay, observer=observer).stable

    if not ok(1.0):
        raise ParameterError("the nominal loop (b_plant = b) is unstable: no stable b range")
    grid_up = np.geomspace(1.0, high, points // 2 + 1)[1:]
    grid_down = np.geomspace(1.0, low, points // 2 + 1)[1:]
    bounds: list[float | None] = []
    for grid in (grid_down, grid_up):
        prev, edge = 1.0, None
        for rho in grid:
            if not ok(float(rho)):
                edge = _bisect(ok, prev, float(rho))
                break
            prev = float(rho)
        bounds.append(edge)
    return bounds[0], bounds[1]


def delay_margin(params: PtosParams, b_ratio: float = 1.0, *, observer: bool = True,
                 max_delay: float | None = None, resolution: int = 4,
                 below: bool = False) -> float:
    """The plant's input delay beyond the one the controller models (``params.input_delay``)
    at which the loop becomes unstable [s]: the smallest extra delay (scan in steps of
    T / resolution up to ``max_delay``, default 20 T, then bisection); inf if none; 0 if the
    loop with the modelled delay is unstable. ``below``: the shortfall instead (a plant
    faster than modelled, scanned down to no delay; inf if stable down to it)."""
    T = params.T
    modelled = params.input_delay
    limit = 20.0 * T if max_delay is None else max_delay
    if below:
        limit = min(limit, modelled)
    sign = -1.0 if below else 1.0

    def ok(extra: float) -> bool:
        return linear_loop(params, b_ratio, max(modelled + sign * extra, 0.0),
                           observer=observer).stable

    if not ok(0.0):
        return 0.0
    prev = 0.0
    steps = np.arange(1, int(math.ceil(limit / T * resolution - 1e-9)) + 1) * (T / resolution)
    for extra in np.minimum(steps, limit):
        if not ok(float(extra)):
            return _bisect(ok, prev, float(extra))
        prev = float(extra)
    return math.inf


def overshoot_percent(y: np.ndarray, r: float) -> np.ndarray:
    """Overshoot [%] of step responses y (rows) to r: 100 max(0, max(y) / r - 1)."""
    return 100.0 * np.maximum(0.0, np.max(y, axis=-1) / r - 1.0)


@dataclass(frozen=True)
class StabilityMap:
    """Classes (UNSTABLE / OVERSHOOT / FINE) on the grid b_ratio (rows) x input_delay (cols)."""

    b_ratio: np.ndarray
    input_delay: np.ndarray  # [s]
    classes: np.ndarray  # int, shape (len(b_ratio), len(input_delay))
    overshoot: np.ndarray  # [%], NaN where unstable


def stability_map(params: PtosParams, b_ratio: np.ndarray, input_delay: np.ndarray, *,
                  duration: float = 1.0, step: float | None = None) -> StabilityMap:
    """Classify each (rho, tau) of the grid; the overshoot is that of a step to ``step`` [rad]
    (default y_l / 2, inside the linear zone) over ``duration`` [s]."""
    ratios = np.asarray(b_ratio, dtype=float)
    delays = np.asarray(input_delay, dtype=float)
    r = params.y_l / 2.0 if step is None else step
    history = history_for(params.T, max(float(delays.max()), params.input_delay))
    loops = [linear_loop(params, float(rho), float(tau), history=history)
             for rho in ratios for tau in delays]
    stable = np.array([lp.stable for lp in loops])
    over = np.full(stable.size, np.nan)
    idx = np.flatnonzero(stable)
    if idx.size:
        y = step_responses([loops[i] for i in idx], r, int(round(duration / params.T)))
        over[idx] = overshoot_percent(y, r)
    classes = np.where(~stable, UNSTABLE, np.where(over > OVERSHOOT_LIMIT, OVERSHOOT, FINE))
    shape = (ratios.size, delays.size)
    return StabilityMap(ratios, delays, classes.reshape(shape).astype(int), over.reshape(shape))


def observer_poles(params: PtosParams) -> tuple[np.ndarray, np.ndarray]:
    """(z, s): the observer's discrete poles (eigenvalues of F) and s = ln(z) / T [rad/s]."""
    f, _, _, _ = delayed_observer_matrices(params)
    z = np.linalg.eigvals(f)
    z = z[np.argsort(z.imag)]
    return z, np.log(z.astype(complex)) / params.T


def continuous_delay_margin(params: PtosParams) -> float:
    """Delay margin [s] of the continuous loop b (k1 + k2 s) / s^2 with the true state:
    phase margin atan(k2 w_c / k1) / w_c, w_c^4 = b^2 (k1^2 + k2^2 w_c^2)."""
    b, k1, k2 = params.b, params.k1, params.k2
    wc2 = 0.5 * (b * b * k2 * k2 + math.sqrt(b**4 * k2**4 + 4.0 * b * b * k1 * k1))
    wc = math.sqrt(wc2)
    return math.atan(k2 * wc / k1) / wc


def _complex(z: np.ndarray) -> list[list[float]]:
    return [[float(c.real), float(c.imag)] for c in np.asarray(z, dtype=complex)]


def analyse(params: PtosParams) -> dict[str, Any]:
    """Everything ``ptos design`` prints, as plain data (complex numbers as [re, im])."""
    z_obs, s_obs = observer_poles(params)
    nominal = linear_loop(params, 1.0, params.input_delay)
    rho_low, rho_high = b_ratio_range(params, params.input_delay)
    return {
        "gains": {"k1": params.k1, "k2": params.k2, "J_p": params.J_p, "omega_n": params.omega_n,
                  "e_m": params.e_m if math.isfinite(params.e_m) else None},
        "observer": {"z": _complex(z_obs), "s": _complex(s_obs),
                     "s_design": _complex(np.array(butterworth_poles(params.omega_o)))},
        "loop": {"poles_z": _complex(nominal.poles()),
                 "poles_s": _complex(np.log(nominal.poles().astype(complex)) / params.T),
                 "spectral_radius": nominal.spectral_radius,
                 "b_ratio_low": rho_low, "b_ratio_high": rho_high,
                 "input_delay": params.input_delay,
                 "delay_margin": _finite(delay_margin(params)),
                 "delay_margin_below": (_finite(delay_margin(params, below=True))
                                        if params.input_delay > 0.0 else None),
                 "delay_margin_state_feedback_continuous": continuous_delay_margin(params)},
    }


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None
