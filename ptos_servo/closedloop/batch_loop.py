"""Closed-loop batch simulator: the PTOS controller and its plant for N scenarios at once.

Each scenario is one step move from rest at 0 to ``target`` [rad] with its own controller
parameters (:class:`~ptos_servo.core.params.PtosParams`: b, u_max, zeta, y_l, alpha,
omega_o, k_p, v_max, T), plant gain b_plant, load, encoder, noise and input delay. The loop
is the one of :func:`ptos_servo.closedloop.simulate.simulate`: at t_k = k T the controller reads
the encoder, computes u_k, and the plant holds u_k over [t_k + tau, t_{k+1} + tau) (tau: the
``input_delay``, 0 <= tau < T; over [t_k, t_k + tau) u_{k-1} still acts).

The law is the scalar controller's (the compiled kernels in
:mod:`ptos_servo.closedloop.batch_kernels` mirror :meth:`PtosController.step`); every derived
quantity comes from the scalar code: gains from PtosParams, the hand-over distance from
:func:`~ptos_servo.core.controller.handover_distance`, the current-lag terms from
:func:`~ptos_servo.core.controller.current_lag_terms`, the speed stage's deficit terms from
:func:`~ptos_servo.core.speed_stage.deficit_terms`, the regulated speed from
:func:`~ptos_servo.core.speed_stage.speed_target`, the observer's (F, G, H), its
delayed-input column G_d (G1, zero without the controller's input_delay) and the current
lag's known-input gain G_q from
:class:`~ptos_servo.core.observer.ExtendedStateObserver`, the PMSM's coefficients from
:class:`~ptos_sim.motor.MotorCoefficients` / :class:`~ptos_sim.current_loop.LoopCoefficients`.

Why numba and not numpy: the open-loop numpy PMSM batch (ptos_sim.batch, ~150 array
operations a current-loop tick, each with microseconds of dispatch) is the in-run baseline
of bench/bench_batch.py; the compiled closed loop is measured there against it (doc/benchmarks.md).
The metrics are accumulated inside the kernels, so ``record=False`` needs O(N) memory.

Plants: ``"double-integrator"`` ((1), exact between samples, load = d [A], encoder exact or
quantised with ``counts_per_rev``) and ``"pmsm"`` ((22) with the 20 kHz current loops of
:mod:`ptos_sim.current_loop`, load = T_L [N·m], encoder ``counts_per_rev`` default 10 000).
Encoder noise: N(0, noise_std^2) [rad] added before quantisation, from
``numpy.random.default_rng(seed)`` per scenario (reproducible, not the scalar Encoder's
sequence).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np

from ptos_servo.closedloop import batch_kernels as K
from ptos_servo.core.controller import current_lag_terms, handover_distance
from ptos_servo.core.observer import ExtendedStateObserver, current_lag
from ptos_servo.core.speed_stage import deficit_terms, speed_target
from ptos_servo.core.params import PtosParams
from ptos_servo.errors import ParameterError
from ptos_servo.validation import spec_field, validate_fields

PLANTS: tuple[str, ...] = ("double-integrator", "pmsm")

#: Window of the steady-state error at the end of a run [s] (the scalar metric's default).
TAIL = 0.05


@dataclass(frozen=True)
class Scenario:
    """One closed-loop move of the batch (SI units)."""

    target: float = spec_field(2 * math.pi, "set-point of the step from rest at 0", "rad")
    params: PtosParams = field(default_factory=PtosParams)
    b_plant: float = spec_field(
        0.0, "plant gain b of (1) (b = k_t/J for the PMSM); 0 = the controller's b", "rad/(s^2 A)", low=0.0
    )
    load: float = spec_field(
        0.0, "constant load: d [A] on the double integrator, T_L [N m] on the PMSM", "A or N m"
    )
    counts_per_rev: int = spec_field(
        -1, "encoder counts per revolution; 0 = exact position; -1 = plant default", "", low=-1
    )
    noise_std: float = spec_field(0.0, "encoder noise standard deviation", "rad", low=0.0)
    seed: int = spec_field(0, "seed of this scenario's encoder noise", "", low=0)
    input_delay: float = spec_field(
        0.0, "delay from the sample to the command acting (0 <= tau < T)", "s", low=0.0
    )

    def __post_init__(self) -> None:
        validate_fields(self)
        if self.target == 0.0:
            raise ParameterError("target = 0.0: a move needs a non-zero target")
        if self.params.input_delay >= self.params.T:
            raise ParameterError(
                f"params.input_delay = {self.params.input_delay!r}: the batch kernels model a "
                f"controller delay below T = {self.params.T} (no predictor of whole periods); "
                "ptos_servo.closedloop.simulate runs it")
        if self.input_delay >= self.params.T:
            raise ParameterError(
                f"input_delay = {self.input_delay!r}: allowed range is [0, T = {self.params.T})"
            )

    @property
    def plant_b(self) -> float:
        """The plant's b [rad/(s^2 A)]."""
        return self.b_plant if self.b_plant > 0.0 else self.params.b

    def with_(self, **changes: Any) -> "Scenario":
        """A copy with some fields changed."""
        return replace(self, **changes)


@dataclass(frozen=True)
class BatchMetrics:
    """Step-response metrics of every scenario, arrays of shape (N,), as defined in
    :mod:`ptos_servo.core.metrics` (settling time [s], NaN if not settled; overshoot [%];
    peak |v| [rad/s] and its excess over v_max [%]; max |y - target| over the last 50 ms [rad])."""

    settling_time: np.ndarray
    overshoot_percent: np.ndarray
    peak_speed: np.ndarray
    speed_excess_percent: np.ndarray
    steady_state_error: np.ndarray


@dataclass(frozen=True)
class BatchResult:
    """Metrics, and records at the controller instants t_k as arrays of shape (N, n)
    (scenario, sample; None when run with ``record=False``).

    y, v: the plant's true position [rad] and speed [rad/s]; y_meas the encoder; u the
    saturated control [A] held from t_k (+ tau); v_hat, d_hat the observer's estimates;
    mode the :class:`~ptos_servo.core.controller.Mode` values.
    """

    scenarios: tuple[Scenario, ...]
    t: np.ndarray
    metrics: BatchMetrics
    y: np.ndarray | None
    y_meas: np.ndarray | None
    v: np.ndarray | None
    u: np.ndarray | None
    v_hat: np.ndarray | None
    d_hat: np.ndarray | None
    mode: np.ndarray | None


def _controller_row(p: PtosParams) -> tuple[np.ndarray, np.ndarray]:
    """The kernels' controller and observer coefficients of one parameter set."""
    c = np.zeros(K.N_CTRL)
    c[K.C_K2] = p.k2
    c[K.C_LIN] = p.k1 / p.k2
    c[K.C_TWO_B_ALPHA_U] = 2.0 * p.b * p.alpha * p.u_max
    c[K.C_J_P] = p.J_p
    c[K.C_Y_L] = p.y_l
    c[K.C_U_MAX] = p.u_max
    c[K.C_V_MAX] = speed_target(p)
    c[K.C_E_H] = handover_distance(p)
    c[K.C_LIMITED] = 1.0 if p.speed_limited else 0.0
    deficit = deficit_terms(p)
    c[K.C_DEFICIT] = 1.0 if deficit.kb > 0.0 else 0.0
    c[K.C_KB], c[K.C_ONE_KB], c[K.C_BT], c[K.C_K_P], c[K.C_LAG_MEAN] = deficit
    observer = ExtendedStateObserver(p)
    c[K.C_LAGGED] = 1.0 if p.tau_i > 0.0 else 0.0
    c[K.C_LAG_A], c[K.C_B_TAU_I] = current_lag_terms(p)
    c[K.C_LAG_EY] = current_lag(p.b, p.T, p.tau_i).e_y
    c[K.C_LAG_G0], c[K.C_LAG_G1] = observer.lag_gain
    f, g, h = observer.matrices
    g_d = observer.g1
    o = np.array([f[0, 0], f[0, 1], f[1, 0], f[1, 1], g[0], g[1], h[0], h[1], g_d[0], g_d[1]])
    return c, o


def _controller_table(scenarios: Sequence[Scenario]) -> tuple[np.ndarray, np.ndarray]:
    """(N, N_CTRL) and (N, N_OBS) coefficient tables, one row per scenario, each distinct
    parameter set derived once (scenarios sharing one PtosParams object are matched by
    identity: hashing a frozen dataclass of 17 fields per scenario cost more than the
    double integrator's whole simulation of a batch)."""
    by_id: dict[int, int] = {}
    by_value: dict[PtosParams, int] = {}
    rows: list[tuple[np.ndarray, np.ndarray]] = []
    index = np.empty(len(scenarios), dtype=np.intp)
    for j, s in enumerate(scenarios):
        k = by_id.get(id(s.params))
        if k is None:
            k = by_value.setdefault(s.params, len(rows))
            if k == len(rows):
                rows.append(_controller_row(s.params))
            by_id[id(s.params)] = k  # the scenarios hold every params object: ids stay valid
        index[j] = k
    ctrl = np.array([c for c, _ in rows])[index]
    obs = np.array([o for _, o in rows])[index]
    return ctrl, obs


def _noise(scenarios: Sequence[Scenario], n: int) -> np.ndarray:
    if not any(s.noise_std > 0.0 for s in scenarios):
        return np.zeros((len(scenarios), 0))
    out = np.zeros((len(scenarios), n))
    for j, s in enumerate(scenarios):
        if s.noise_std > 0.0:
            out[j] = np.random.default_rng(s.seed).normal(0.0, s.noise_std, n)
    return out


def _di_table(scenarios: Sequence[Scenario]) -> np.ndarray:
    """(N, N_DI): plant b, load d [A], encoder resolution [rad] (0 = exact), input delay [s]."""
    plant = np.array([(s.plant_b, s.load, s.counts_per_rev, s.input_delay) for s in scenarios], dtype=float)
    counts = plant[:, 2]
    plant[:, 2] = np.where(counts > 0, 2.0 * math.pi / np.where(counts > 0, counts, 1.0), 0.0)
    return plant


def _pmsm_table(scenarios: Sequence[Scenario], config: object, h: float) -> np.ndarray:
    from ptos_sim.current_loop import LoopCoefficients
    from ptos_sim.motor import MotorCoefficients, for_step
    from ptos_sim.params import EncoderParams, PmsmConfig

    config = config if config is not None else PmsmConfig()
    assert isinstance(config, PmsmConfig)
    plant = np.zeros((len(scenarios), K.N_PMSM))
    for j, s in enumerate(scenarios):
        motor = replace(config.motor, b=s.plant_b)
        counts = config.encoder.counts_per_rev if s.counts_per_rev <= 0 else s.counts_per_rev
        plant[j, K.P_MOTOR:K.P_LOOP] = for_step(MotorCoefficients.of(motor), h)
        plant[j, K.P_LOOP:K.P_LOAD] = LoopCoefficients.of(config.current_loop, motor)
        plant[j, K.P_LOAD] = s.load
        plant[j, K.P_COULOMB] = motor.coulomb
        plant[j, K.P_RES] = EncoderParams(counts_per_rev=counts).resolution
        plant[j, K.P_DELAY_TICKS] = round(s.input_delay / h)
    return plant


def simulate_batch(
    scenarios: Sequence[Scenario],
    duration: float,
    plant: str = "double-integrator",
    *,
    pmsm_config: object = None,
    record: bool = True,
    threads: int = 0,
) -> BatchResult:
    """Run every scenario for ``duration`` [s] (round(duration / T) samples) from rest at 0.

    All scenarios share T. ``pmsm_config``: a :class:`ptos_sim.params.PmsmConfig` for the
    motor, current loops and default encoder (its b is replaced by each scenario's b_plant).
    ``record``: keep the (N, n) records (False: metrics only, less memory and time).
    ``threads``: numba threads for this call (0: numba's default, all cores).
    """
    import numba

    scenarios = tuple(scenarios)
    if not scenarios:
        raise ParameterError("simulate_batch needs at least one scenario")
    if plant not in PLANTS:
        raise ParameterError(f"plant = {plant!r}: allowed values are {PLANTS}")
    periods = {s.params.T for s in scenarios}
    if len(periods) != 1:
        raise ParameterError(f"T = {sorted(periods)}: all scenarios of a batch share T")
    T = periods.pop()
    n = max(1, int(round(duration / T)))
    t = np.arange(n) * T
    tail_start = float(t[-1] - TAIL)
    ctrl, obs = _controller_table(scenarios)
    target = np.array([s.target for s in scenarios], dtype=float)
    noise = _noise(scenarios, n)
    rec = np.zeros((K.N_REC, len(scenarios), n) if record else (0, 1, 1))
    met = np.zeros((len(scenarios), K.N_MET))
    previous = numba.get_num_threads()
    numba.set_num_threads(threads or numba.config.NUMBA_NUM_THREADS)
    try:
        if plant == "double-integrator":
            K.run_double_integrator(ctrl, obs, _di_table(scenarios), target, noise, T, n, tail_start, rec, met)
        else:
            from ptos_sim.params import PmsmConfig

            h = (pmsm_config or PmsmConfig()).current_loop.period  # type: ignore[attr-defined]
            ticks = int(round(T / h))
            if abs(ticks * h - T) > 1e-9 * T:
                raise ParameterError(f"T = {T} is not a whole number of current-loop periods {h}")
            table = _pmsm_table(scenarios, pmsm_config, h)
            K.run_pmsm(ctrl, obs, table, target, noise, ticks, h, T, n, tail_start, rec, met)
    finally:
        numba.set_num_threads(previous)
    metrics = _metrics(met, target, np.array([s.params.v_max for s in scenarios]), T, n)
    channels = [rec[c] for c in range(K.N_REC)] if record else [None] * K.N_REC
    y, y_meas, v, u, v_hat, d_hat, mode = channels
    if mode is not None:
        mode = mode.astype(np.int8)
    return BatchResult(scenarios, t, metrics, y, y_meas, v, u, v_hat, d_hat, mode)


def _metrics(met: np.ndarray, target: np.ndarray, v_max: np.ndarray, T: float, n: int) -> BatchMetrics:
    """The online accumulators turned into the metrics of :mod:`ptos_servo.core.metrics`."""
    size = np.abs(target)
    tol = K.BAND * size
    last = met[:, K.M_LAST_OUT]
    settling = np.zeros(len(target))
    inside_after = (last >= 0) & (last < n - 1)
    k = last[inside_after]
    e0, e1 = met[inside_after, K.M_ERR_OUT], met[inside_after, K.M_ERR_IN]
    frac = (e0 - tol[inside_after]) / (e0 - e1)
    settling[inside_after] = k * T + frac * ((k + 1) * T - k * T)
    settling[last == n - 1] = np.nan
    peak = met[:, K.M_PEAK]
    return BatchMetrics(
        settling_time=settling,
        overshoot_percent=np.maximum(0.0, met[:, K.M_BEYOND]) / size * 100.0,
        peak_speed=peak,
        speed_excess_percent=np.maximum(0.0, peak / v_max - 1.0) * 100.0,
        steady_state_error=met[:, K.M_TAIL_ERR],
    )
