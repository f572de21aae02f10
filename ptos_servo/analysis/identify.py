"""Identification of the plant gain b, friction and load from a recorded run (pure).

Model (the PMSM (22) reduced to the position loop, in the units of (1)):

    y'' = b u(t - tau) - a_v y' - a_c sign(y') - a_L

b = k_t / J [rad/(s^2 A)]; a_v = k_b / J [1/s] (viscous), a_c = T_c / J [rad/s^2] (Coulomb),
a_L = T_L / J [rad/s^2] (constant load); u = the i_q command [A], held from its sample
t_k = k T to the next (zero-order hold) and acting tau [s] later (transport delay, or the
first-order lag of a fast current loop, which has the same effect to first order).

Method: least squares on windowed second differences of the encoder position. For a window
of half width H = h T centred on a sample t_k, with the triangle K(s) = H - |s| (|s| <= H),

    D_k = y_{k+h} - 2 y_k + y_{k-h} = int K(s) y''(t_k + s) ds
        = b X_k(tau) - a_v V_k - a_c H^2 s_k - a_L H^2

exactly, where X_k(tau) = int K(s) u(t_k + s - tau) ds is computed in closed form from the
piecewise-constant commands, V_k = int K(s) y'(t_k + s) ds = int_0^H y(t_k+s) ds
- int_{-H}^0 y(t_k+s) ds (trapezoid rule on the samples: no numerical derivative) and
s_k = sign of the window's speed. For fixed tau the model is linear in (b, a_v, a_c, a_L):
ordinary least squares; tau in [0, 2T] is chosen by minimising the residual (separable
least squares, scipy.optimize.minimize_scalar), unless given.

Assumptions: samples uniformly spaced by T with the command that answers each sample (a
bag's ``iq_command`` is stamped with the encoder sample it answers); the current follows
its command up to a short lag, which tau absorbs. The b found is the gain from command to
acceleration -- what the position loop sees. A current loop with a tracking error during an
acceleration makes it smaller than k_t / J: the simulator's PID without its dq decoupling
feed-forward trails a ramping back-EMF, ~10 % below its command at u_max, so a lockstep
bag of a b = 840 motor gives b ~ 758 (with decoupling: within 1 %); Coulomb friction only in
windows where the speed keeps one sign, so windows whose two half-window mean speeds are
not both above ``v_min`` in the same direction are left out (at rest the static friction is
unknown); constant load over the run. Errors: white noise on the measured position (encoder
noise; quantisation while moving is close to it). Windows overlap, so their residuals are
correlated through the second-difference operator; the covariance propagates the white
noise through it exactly (:func:`_noise_covariance`, its variance estimated from the
residual), and the intervals are +- z * standard error (z = 1.96 for 95 %). A model error
(e.g. the current loop's dynamics beyond a delay) is not noise: the fit-quality figure's
residual shows it; the noise in V_k (errors in variables) is neglected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from ptos_servo.errors import BagError, ParameterError
from ptos_servo.validation import check_range

#: Names of the fitted coefficients, in order, and their units.
COEFFICIENTS: tuple[tuple[str, str], ...] = (
    ("b", "rad/(s^2 A)"), ("a_v", "1/s"), ("a_c", "rad/s^2"), ("a_L", "rad/s^2"))


@dataclass(frozen=True)
class Identification:
    """Result of :func:`identify` (SI units; ``ci`` = half widths of the confidence intervals).

    ``viscous`` = a_v / b [A s/rad], ``coulomb`` = a_c / b [A] and ``load`` = a_L / b [A] are
    the friction and load as equivalent currents (times k_t: N m s/rad, N m, N m).
    """

    b: float
    a_v: float
    a_c: float
    a_L: float
    ci: dict[str, float]
    tau: float  # [s]
    T: float  # [s]
    half_width: int
    windows: int
    rms_residual: float  # [rad], of D_k
    noise_std: float  # [rad], the position noise the residual implies (white-noise model)
    confidence: float
    D: np.ndarray  # measured D_k [rad]
    D_fit: np.ndarray  # model D_k [rad]
    t: np.ndarray  # window centres [s]

    @property
    def viscous(self) -> float:
        return self.a_v / self.b

    @property
    def coulomb(self) -> float:
        return self.a_c / self.b

    @property
    def load(self) -> float:
        return self.a_L / self.b

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {name: getattr(self, name) for name, _ in COEFFICIENTS}
        out.update(ci=dict(self.ci), confidence=self.confidence, tau=self.tau, T=self.T,
                   half_width=self.half_width, windows=self.windows,
                   rms_residual=self.rms_residual, noise_std=self.noise_std, viscous=self.viscous,
                   coulomb=self.coulomb, load=self.load,
                   units={name: unit for name, unit in COEFFICIENTS}
                   | {"viscous": "A s/rad", "coulomb": "A", "load": "A", "tau": "s"})
        return out


def _triangle_integral(a: np.ndarray, b: np.ndarray, H: float) -> np.ndarray:
    """int_a^b (H - |s|) ds over [a, b] clipped to [-H, H]."""
    a = np.clip(a, -H, H)
    b = np.clip(b, -H, H)

    def primitive(s: np.ndarray) -> np.ndarray:  # d/ds = H - |s|
        return H * s - 0.5 * s * np.abs(s)

    return primitive(b) - primitive(a)


def input_kernel(T: float, h: int, tau: float) -> tuple[np.ndarray, int]:
    """Weights w_j [s^2] and offset j0 such that X_k = sum_j w_j u_{k + j0 + j}: the command
    u_i acts on [i T + tau, (i+1) T + tau) (module docstring)."""
    H = h * T
    lo = -h - 1 - int(math.ceil(tau / T))
    offsets = np.arange(lo, h + 1)
    w = _triangle_integral(offsets * T + tau, (offsets + 1) * T + tau, H)
    return w, lo


def _regressors(y: np.ndarray, u: np.ndarray, T: float, h: int, tau: float,
                v_min: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows of [X, -V, -H^2 s, -H^2], D, centre index) of the usable windows."""
    n = y.size
    w, lo = input_kernel(T, h, tau)
    H = h * T
    k = np.arange(max(h, -lo), n - h)
    X = np.zeros(k.size)
    for j, wj in enumerate(w):
        X += wj * u[k + lo + j]
    D = y[k + h] - 2.0 * y[k] + y[k - h]
    cums = np.concatenate([[0.0], np.cumsum(y)])  # cums[i] = sum y[:i]

    def trapezoid(start: np.ndarray, stop: np.ndarray) -> np.ndarray:  # T * trapz(y[start:stop+1])
        return T * (cums[stop + 1] - cums[start] - 0.5 * (y[start] + y[stop]))

    V = trapezoid(k, k + h) - trapezoid(k - h, k)
    v_before = (y[k] - y[k - h]) / H
    v_after = (y[k + h] - y[k]) / H
    moving = (np.sign(v_before) == np.sign(v_after)) & (np.minimum(np.abs(v_before), np.abs(v_after)) >= v_min)
    keep = moving & np.isfinite(X) & np.isfinite(D) & np.isfinite(V)
    sign = np.sign(v_after)
    rows = np.column_stack([X, -V, -H * H * sign, -np.full(k.size, H * H)])
    return rows[keep], D[keep], k[keep]


def _noise_covariance(rows: np.ndarray, residual: np.ndarray, k: np.ndarray, h: int,
                      n: int) -> tuple[np.ndarray, float]:
    """Covariance of the least-squares coefficients when D carries white position noise of
    variance sigma^2: D = R theta + N n with N the second-difference operator (rows +1, -2, +1
    at k-h, k, k+h), so Cov = sigma^2 (R'R)^-1 R'N N'R (R'R)^-1, and sigma^2 from the residual:
    E|r|^2 = sigma^2 tr((I - P) N N') = sigma^2 (6 K - tr((R'R)^-1 R'N N'R)).
    Returns (Cov, sigma)."""
    xtx_inv = np.linalg.inv(rows.T @ rows)
    rn = np.zeros((rows.shape[1], n))  # R' N, one row a regressor, one column a sample
    for offset, weight in ((-h, 1.0), (0, -2.0), (h, 1.0)):
        for c in range(rows.shape[1]):
            np.add.at(rn[c], k + offset, weight * rows[:, c])
    m = rn @ rn.T
    dof = 6.0 * k.size - float(np.trace(xtx_inv @ m))
    sigma2 = float(residual @ residual) / dof
    return sigma2 * (xtx_inv @ m @ xtx_inv), math.sqrt(sigma2)


def identify(y: np.ndarray, u: np.ndarray, T: float, *, half_width: int = 5,
             tau: float | None = None, v_min: float = 1.0, confidence: float = 0.95,
             t0: float = 0.0) -> Identification:
    """Fit b, a_v, a_c, a_L (module docstring) to positions y [rad] sampled every T [s] and
    the commands u [A] answering those samples (u[k] held over [t_k, t_{k+1})).

    Args:
        half_width: h, the window's half width in samples.
        tau: the input delay [s]; None: estimated in [0, 2T].
        v_min: windows slower than this [rad/s] are left out (Coulomb sign unknown).
        confidence: level of the intervals (normal quantile of the HAC standard errors).
        t0: time of sample 0 [s] (for the figure).
    """
    from scipy.stats import norm

    y = np.asarray(y, dtype=float)
    u = np.asarray(u, dtype=float)
    if y.shape != u.shape or y.ndim != 1:
        raise ParameterError(f"y and u must be 1-D of one length, got {y.shape} and {u.shape}")
    check_range("half_width", half_width, 1, 10_000, integer=True)
    check_range("confidence", confidence, 0.0, 1.0, low_open=True, high_open=True)
    check_range("v_min", v_min, 0.0)
    check_range("T", T, 0.0, low_open=True)
    if tau is not None:
        check_range("tau", tau, 0.0, 100.0 * T)

    def fit(delay: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        rows, D, k = _regressors(y, u, T, half_width, delay, v_min)
        if rows.shape[0] < 4 * rows.shape[1]:
            raise BagError(f"the run is too short to fit: only {rows.shape[0]} usable windows "
                           f"(moving faster than {v_min} rad/s) of {y.size} samples "
                           f"({y.size * T:.3g} s), too few to identify b")
        if np.linalg.matrix_rank(rows) < rows.shape[1]:
            raise BagError(
                f"the run is too short to fit: its {rows.shape[0]} usable windows of "
                f"{y.size} samples ({y.size * T:.3g} s) do not tell b, friction and load apart "
                "(a run needs moves both ways, with speed and command varying)")
        coef, *_ = np.linalg.lstsq(rows, D, rcond=None)
        return coef, rows, D, k, D - rows @ coef

    if tau is None:
        best = minimize_scalar(lambda d: float(np.sum(fit(d)[4] ** 2)), bounds=(0.0, 2.0 * T),
                               method="bounded", options={"xatol": T * 1e-4})
        tau = float(best.x)
    coef, rows, D, k, residual = fit(tau)
    cov, sigma = _noise_covariance(rows, residual, k, half_width, y.size)
    z = float(norm.ppf(0.5 + confidence / 2.0))
    ci = {name: z * math.sqrt(max(cov[i, i], 0.0)) for i, (name, _) in enumerate(COEFFICIENTS)}
    b, a_v, a_c, a_L = (float(c) for c in coef)
    return Identification(b=b, a_v=a_v, a_c=a_c, a_L=a_L, ci=ci, tau=tau, T=T,
                          half_width=half_width, windows=int(D.size),
                          rms_residual=float(np.sqrt(np.mean(residual**2))), noise_std=sigma,
                          confidence=confidence,
                          D=D, D_fit=rows @ coef, t=t0 + k * T)


def samples_from_bag(path: str | Path, encoder: str = "encoder", command: str = "iq_command",
                     encoder_field: str = "position[0]", command_field: str = "iq") -> tuple[np.ndarray, np.ndarray, float, float]:
    """(y [rad], u [A], T [s], t0 [s]) of a bag: the encoder samples and, for each, the command
    stamped with it (the longest run of consecutive samples that all have one)."""
    from ptos_servo.analysis import bag_fields

    bag = bag_fields.open_bag(path)
    available = bag_fields.list_topics(bag)
    enc = bag_fields.require_topic(path, encoder, available)
    cmd = bag_fields.require_topic(path, command, available)
    data = bag_fields.read_fields(bag, {enc: [encoder_field], cmd: [command_field]})
    ts, y = data[enc].stamp, data[enc].fields[encoder_field]
    cs, cu = data[cmd].stamp, data[cmd].fields[command_field]
    if ts.size < 3 or cs.size == 0:
        raise BagError(f"{path}: the run is too short to fit: {ts.size} encoder samples and "
                       f"{cs.size} commands")
    _, first = np.unique(ts, return_index=True)
    ts, y = ts[first], y[first]
    T = float(np.median(np.diff(ts))) * 1e-9
    index = np.searchsorted(cs, ts)
    index = np.clip(index, 0, cs.size - 1)
    matched = cs[index] == ts
    regular = np.concatenate([[False], np.abs(np.diff(ts) * 1e-9 - T) < 0.05 * T])
    ok = matched & np.concatenate([[True], regular[1:]])
    # the longest run of matched, regularly spaced samples
    best, start, best_span = 0, 0, (0, 0)
    for i in range(ok.size + 1):
        if i == ok.size or not ok[i] or (i > start and not regular[i]):
            if i - start > best:
                best, best_span = i - start, (start, i)
            start = i + 1 if i < ok.size and not ok[i] else i
    lo, hi = best_span
    if hi - lo < 3:
        raise BagError(f"{path}: no run of encoder samples with their commands")
    return y[lo:hi], cu[index[lo:hi]], T, float((ts[lo] - ts[0]) * 1e-9)


def write_figure(result: Identification, path: str | Path, title: str = "") -> Path:
    """Fit-quality figure: measured against fitted D_k over time, and the residuals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), dpi=120, sharex=True)
    ax1.plot(result.t, result.D * 1e3, ".", ms=3, label="measured D_k")
    ax1.plot(result.t, result.D_fit * 1e3, "-", lw=0.8, label="model")
    ax1.set_ylabel("y_{k+h} - 2 y_k + y_{k-h} [mrad]")
    ax1.legend(loc="upper right", fontsize=8)
    ax1.set_title(f"{title} b = {result.b:.1f} ± {result.ci['b']:.1f} rad/(s² A), "
                  f"τ = {result.tau * 1e3:.3f} ms, {result.windows} windows", fontsize=9)
    ax2.plot(result.t, (result.D - result.D_fit) * 1e3, ".", ms=3)
    ax2.set_ylabel("residual [mrad]")
    ax2.set_xlabel("t [s]")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
