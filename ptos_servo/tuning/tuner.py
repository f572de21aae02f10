"""``ptos tune``: choose zeta, y_l, alpha, omega_o (and k_p) for the worst case of a set.

Minimises the worst settling ratio over a :class:`~ptos_servo.tuning.scenarios.ScenarioSet`
subject to overshoot <= 2 % and speed excess <= 2 % in every scenario (a penalty:
:meth:`Evaluation.penalised_objective`). Optimiser, on the logarithms of the parameters within
bounds and derivative-free (settling times are piecewise constant in the gains at the
sample resolution): a scrambled Sobol sample of ``explore`` points (scipy.stats.qmc, seeded)
plus the start, then scipy's Nelder-Mead from the best of them with 25 % steps; stopped by
a wall-time and an evaluation budget; the best feasible point seen is returned
(the start if none is better). k_p is tuned only when v_max is finite (otherwise unused).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from scipy.optimize import minimize

from ptos_servo.core.params import OMEGA_O_SAMPLING_FRACTION, PtosParams
from ptos_servo.tuning.scenarios import Evaluation, ScenarioSet, evaluate

#: Search bounds of the tuned parameters (omega_o's upper bound also <= 2 pi/(10 T)).
BOUNDS: dict[str, tuple[float, float]] = {
    "zeta": (0.5, 1.4),
    "y_l": (0.05, 3.0),
    "alpha": (0.5, 0.99),
    "omega_o": (30.0, 400.0),
    "k_p": (0.02, 0.5),
}


class _Budget(Exception):
    """The time or evaluation budget is spent."""


@dataclass
class TuneResult:
    """The start and the best parameters with their evaluations; ``history`` holds
    (evaluation number, objective) of each improvement."""

    start: PtosParams
    start_evaluation: Evaluation
    best: PtosParams
    best_evaluation: Evaluation
    evaluations: int
    elapsed: float
    history: list[tuple[int, float]] = field(default_factory=list)


def tuned_names(params: PtosParams) -> tuple[str, ...]:
    """The parameters the tuner changes for ``params``."""
    names = ("zeta", "y_l", "alpha", "omega_o")
    return names + ("k_p",) if params.speed_limited else names


def _bounds(params: PtosParams, name: str) -> tuple[float, float]:
    low, high = BOUNDS[name]
    if name == "omega_o":
        high = min(high, 0.98 * OMEGA_O_SAMPLING_FRACTION * 2.0 * math.pi / params.T)
    return low, high


def tune(
    start: PtosParams,
    scenario_set: ScenarioSet,
    *,
    max_time: float = 270.0,
    max_evaluations: int = 400,
    explore: int = 32,
    progress: Callable[[str], None] | None = None,
) -> TuneResult:
    """Tune ``start`` over ``scenario_set`` within ``max_time`` [s] and ``max_evaluations``."""
    names = tuned_names(start)
    bounds = [_bounds(start, n) for n in names]
    x0 = np.log([min(max(getattr(start, n), lo), hi) for n, (lo, hi) in zip(names, bounds)])
    t0 = time.monotonic()
    start_eval = evaluate(start, scenario_set)
    best: dict[str, Any] = {"objective": start_eval.penalised_objective(), "params": start, "eval": start_eval}
    count = {"n": 1}
    history: list[tuple[int, float]] = [(1, best["objective"])]

    def params_of(x: np.ndarray) -> PtosParams:
        values = {n: float(min(max(math.exp(v), lo), hi)) for n, v, (lo, hi) in zip(names, x, bounds)}
        return start.replace(**values)

    def objective(x: np.ndarray) -> float:
        if count["n"] >= max_evaluations or time.monotonic() - t0 >= max_time:
            raise _Budget
        params = params_of(x)
        ev = evaluate(params, scenario_set)
        count["n"] += 1
        value = ev.penalised_objective()
        if value < best["objective"]:
            best.update(objective=value, params=params, eval=ev)
            history.append((count["n"], value))
        if progress is not None:
            shown = ", ".join(f"{n}={getattr(best['params'], n):.4g}" for n in names)
            progress(f"eval {count['n']:4d}  {time.monotonic() - t0:6.1f} s  "
                     f"this {value:7.4f}  best worst-ratio {best['objective']:7.4f}  ({shown})")
        return value

    log_bounds = [(math.log(lo), math.log(hi)) for lo, hi in bounds]
    try:
        if explore > 0:
            from scipy.stats import qmc

            lows, highs = np.array(log_bounds).T
            for point in qmc.scale(qmc.Sobol(len(names), seed=0).random(explore), lows, highs):
                objective(point)
            x0 = np.log([getattr(best["params"], n) for n in names])
        simplex = [x0] + [x0 + np.log(1.25) * np.eye(len(names))[i] * (1 if i % 2 == 0 else -1)
                          for i in range(len(names))]
        minimize(objective, x0, method="Nelder-Mead", bounds=log_bounds,
                 options={"initial_simplex": np.array(simplex), "maxfev": max_evaluations,
                          "xatol": 1e-3, "fatol": 1e-4})
    except _Budget:
        pass
    return TuneResult(start, start_eval, best["params"], best["eval"], count["n"],
                      time.monotonic() - t0, history)
