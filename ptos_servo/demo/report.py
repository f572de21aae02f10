"""Turn a campaign's bags into figures, ``report.md`` rows and ``summary.json`` entries.

Every number comes from analysing the recorded bag (:mod:`ptos_servo.analysis`), exactly as
``ptos analyze`` would; the physical limit is the core's (±2 % band, |u| ≤ u_max, and
|v| ≤ v_max where the run has a speed limit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from ptos_servo.analysis.moves import Move, analyze, finite_or_none
from ptos_servo.analysis.run_data import RunData
from ptos_servo.demo.campaigns import Campaign, Scenario
from ptos_servo.demo.runner import scenario_parameters
from ptos_servo.paramfile import node_parameters


@dataclass(frozen=True)
class ScenarioResult:
    """A scenario's analysed run: its moves (the first is the move of the paper's number)."""

    scenario: Scenario
    bag: Path
    run: RunData
    moves: tuple[Move, ...]
    wall_time: float

    @property
    def first(self) -> Move | None:
        return self.moves[0] if self.moves else None

    @property
    def deviation(self) -> float | None:
        """Our first move's settling time minus the paper's [s], where both exist."""
        move = self.first
        if move is None or self.scenario.paper is None or not math.isfinite(move.settling_time):
            return None
        return move.settling_time - self.scenario.paper


def limit_parameters(scenario: Scenario) -> tuple[float, float, float]:
    """(u_max [A], b [rad/(s^2 A)], v_max [rad/s]) of the physical limit of a scenario's
    run, from the parameter file the run used: the controller's current limit u_max and
    speed limit v_max, the simulated motor's b (whatever b the controller assumes, Fig. 14)."""
    document = scenario_parameters(scenario)
    controller = node_parameters(document, "controller") or {}
    motor = (node_parameters(document, "simulator") or {})["motor"]
    return float(controller["u_max"]), float(motor["b"]), float(controller.get("v_max", math.inf))


def scenario_result(scenario: Scenario, bag: Path, wall_time: float) -> ScenarioResult:
    """Read the scenario's ``bag`` and measure its moves against the physical limit
    (:func:`limit_parameters`)."""
    run = RunData.from_bag(bag, label=scenario.label)
    u_max, b, v_max = limit_parameters(scenario)
    moves = analyze(run, u_max=u_max, b=b, v_max=v_max)
    return ScenarioResult(scenario, bag, run, tuple(moves), wall_time)


def write_campaign_figures(campaign: Campaign, results: Sequence[ScenarioResult], out_dir: Path) -> list[Path]:
    """The campaign's figures (four panels, dq panel where motor state exists) in ``out_dir``."""
    from ptos_servo.analysis.figures import write_figures

    written = write_figures([r.run for r in results], out_dir, stem=campaign.name, title=campaign.title)
    return [Path(p) for p in written]


def format_cell(value: float | None, digits: int = 4) -> str:
    """A table cell: the value with ``digits`` decimals, "–" where it is not defined."""
    value = finite_or_none(value)
    return "–" if value is None else f"{value:.{digits}f}"


def markdown_table(results: Sequence[ScenarioResult]) -> list[str]:
    """Rows of the report's table for one campaign (every move of every run)."""
    lines = ["| run | move | paper [s] | settling [s] | Δ paper [ms] | overshoot [%] | "
             "steady-state error [rad] | peak speed [rad/s] | limit [s] | ratio |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for result in results:
        for index, move in enumerate(result.moves):
            paper = result.scenario.paper if index == 0 else None
            delta = result.deviation if index == 0 else None
            lines.append(
                f"| {result.scenario.label} | {move.y0:.3f} → {move.target:.3f} rad | {format_cell(paper, 3)} | "
                f"{format_cell(move.settling_time)} | {format_cell(None if delta is None else 1e3 * delta, 1)} | "
                f"{format_cell(move.overshoot, 2)} | {move.steady_state_error:.2e} | {format_cell(move.peak_speed, 1)} | "
                f"{format_cell(move.limit)} | {format_cell(move.ratio, 3)} |")
        if not result.moves:
            lines.append(f"| {result.scenario.label} | no move recorded | | | | | | | | |")
    return lines


def summary_entry(result: ScenarioResult, root: Path) -> dict[str, Any]:
    """The scenario's record in ``summary.json`` (SI units; None where not defined)."""
    return {
        "name": result.scenario.name,
        "label": result.scenario.label,
        "plant": result.scenario.plant,
        "controller": {k: finite_or_none(v) for k, v in result.scenario.controller.items()},
        "simulator": {k: finite_or_none(v) for k, v in result.scenario.simulator.items()},
        "bag": str(result.bag.relative_to(root)),
        "paper_settling_time": result.scenario.paper,
        "deviation": result.deviation,
        "wall_time": result.wall_time,
        "moves": [m.as_dict() for m in result.moves],
    }
