"""Scenario sets of the tuner and their evaluation on the batch simulator.

A set is the factorial product of targets x b_plant/b x loads x input delays, with the rig's
encoder (10 000 counts/rev) on. Loads oppose the move (T_L > 0 on the PMSM as in the paper's
Figs. 10-14, d = -T_L/k_t < 0 on the double integrator), up to rated (0.64 N m, 0.9 A). The score of one scenario is its settling ratio

    rho = t_s / t_min

with t_min the minimum time into the ±2 % band from rest with |u| <= u_max on the scenario's
true plant and load (:func:`ptos_servo.core.limits.band_entry_time` with the opposing load
d_L [A]: acceleration b (u_max - d_L), braking b (u_max + d_L)). Constraints in every scenario: overshoot <= 2 % and speed excess over v_max <= 2 %,
and the move must settle within the run.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ptos_servo.closedloop.batch_loop import BatchMetrics, Scenario, simulate_batch
from ptos_servo.core.limits import band_entry_time
from ptos_servo.core.params import PtosParams

PI = math.pi
#: The paper rig's torque constant k_t [N m/A], rated torque [N m] and T_L / k_t [A].
K_T = 0.712
RATED_TORQUE = 0.64
RATED_D = RATED_TORQUE / K_T
#: The measured command latency of the realtime loop (median, ~0.7 ms) [s].
MEASURED_LATENCY = 0.0007
#: Constraint limits [%].
MAX_OVERSHOOT = 2.0
MAX_SPEED_EXCESS = 2.0


@dataclass(frozen=True)
class ScenarioSet:
    """The factorial scenario set the tuner scores (loads as fractions of rated)."""

    plant: str = "pmsm"
    targets: tuple[float, ...] = (PI, 2 * PI, 4 * PI, 8 * PI, 16 * PI)
    b_ratios: tuple[float, ...] = (0.75, 1.0, 1.25)
    load_fractions: tuple[float, ...] = (0.0, 1.0)
    delays: tuple[float, ...] = (0.0, MEASURED_LATENCY)
    counts_per_rev: int = 10000

    def scenarios(self, params: PtosParams) -> list[Scenario]:
        """The scenarios with controller parameters ``params`` (nominal ones first per target)."""
        # a load opposing the move: T_L > 0 on the PMSM, d < 0 on the double integrator
        rated = RATED_TORQUE if self.plant == "pmsm" else -RATED_D
        out = []
        for target, ratio, load, delay in itertools.product(
            self.targets, self.b_ratios, self.load_fractions, self.delays
        ):
            out.append(Scenario(target=target, params=params, b_plant=params.b * ratio,
                                load=load * rated, counts_per_rev=self.counts_per_rev,
                                input_delay=delay))
        return out

    def duration(self, params: PtosParams) -> float:
        """Run length [s]: 1.8 times the slowest physical limit of the set plus 0.15 s."""
        return run_length(self.scenarios(params), self.plant)


def opposing_load(s: Scenario, plant: str) -> float:
    """The scenario's load as an opposing equivalent current d_L [A] (for a positive move)."""
    d = s.load / K_T if plant == "pmsm" else -s.load
    return d if s.target > 0 else -d


def is_nominal(s: Scenario) -> bool:
    """b_plant = b, no load, no delay."""
    return s.plant_b == s.params.b and s.load == 0.0 and s.input_delay == 0.0


@dataclass(frozen=True)
class Evaluation:
    """Scores of one parameter set over a scenario set (arrays of shape (N,))."""

    scenarios: tuple[Scenario, ...]
    metrics: BatchMetrics
    limit: np.ndarray
    ratio: np.ndarray

    @property
    def feasible(self) -> np.ndarray:
        """Per scenario: settled, overshoot and speed excess within their limits."""
        m = self.metrics
        return (np.isfinite(m.settling_time) & (m.overshoot_percent <= MAX_OVERSHOOT)
                & (m.speed_excess_percent <= MAX_SPEED_EXCESS))

    @property
    def worst_ratio(self) -> float:
        return float(np.nanmax(np.where(np.isfinite(self.ratio), self.ratio, np.inf)))

    def by_target(self) -> dict[float, dict[str, float]]:
        """Per target: nominal and worst settling [s] and ratio."""
        out: dict[float, dict[str, float]] = {}
        targets = np.array([s.target for s in self.scenarios])
        nominal = np.array([is_nominal(s) for s in self.scenarios])
        ts = self.metrics.settling_time
        for target in sorted(set(targets.tolist())):
            rows = targets == target
            nom = rows & nominal
            worst = np.where(np.isfinite(ts[rows]), ts[rows], np.inf).max()
            out[target] = {
                "nominal_settling": float(ts[nom][0]) if nom.any() else math.nan,
                "nominal_ratio": float(self.ratio[nom][0]) if nom.any() else math.nan,
                "worst_settling": float(worst),
                "worst_ratio": float(np.where(np.isfinite(self.ratio[rows]), self.ratio[rows], np.inf).max()),
                "max_overshoot": float(self.metrics.overshoot_percent[rows].max()),
            }
        return out

    def penalised_objective(self) -> float:
        """Worst ratio, plus 10 and the summed violations when any constraint fails."""
        m = self.metrics
        settled = np.isfinite(m.settling_time)
        violation = (np.maximum(0.0, m.overshoot_percent - MAX_OVERSHOOT).sum()
                     + np.maximum(0.0, m.speed_excess_percent - MAX_SPEED_EXCESS).sum()
                     + 5.0 * (~settled).sum())
        worst = float(np.max(np.where(settled, self.ratio, 0.0)))
        return worst if violation == 0.0 else worst + 10.0 + float(violation)


def limits(scenarios: Sequence[Scenario], plant: str) -> np.ndarray:
    """The physical limit t_min [s] of every scenario (load included)."""
    return np.array([band_entry_time(s.target, s.plant_b, s.params.u_max, s.params.v_max,
                                     d_load=opposing_load(s, plant)) for s in scenarios])


def run_length(scenarios: Sequence[Scenario], plant: str) -> float:
    """Simulated time [s] for a batch: 1.8 x its slowest physical limit + 0.15 s."""
    return 1.8 * float(limits(scenarios, plant).max()) + 0.15


def evaluate(params: PtosParams, scenario_set: ScenarioSet) -> Evaluation:
    """Run ``params`` over the set (batch simulator, metrics only)."""
    scenarios = scenario_set.scenarios(params)
    limit = limits(scenarios, scenario_set.plant)
    result = simulate_batch(scenarios, 1.8 * float(limit.max()) + 0.15, scenario_set.plant, record=False)
    return Evaluation(result.scenarios, result.metrics, limit, result.metrics.settling_time / limit)
