"""The demo's acceptance checks against the paper: what "reproduced" means.

* Table 2 (double integrator): each run's settling time within ±3 ms of the paper's.
* Fig. 9 (PMSM, no load): each first move's settling time within ±10 % of the paper's.
Runs without a published number are reported, not checked.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from ptos_servo.demo.report import ScenarioResult

#: Tolerances by campaign: (absolute [s], relative) -- a run passes within either.
TOLERANCES: dict[str, tuple[float, float]] = {"table2": (0.003, 0.0), "fig9": (0.0, 0.10)}


@dataclass(frozen=True)
class Check:
    """One comparison with the paper."""

    campaign: str
    label: str
    paper: float
    ours: float | None
    passed: bool

    def line(self) -> str:
        ours = "not settled" if self.ours is None else f"{self.ours:.4f} s"
        return f"{'PASS' if self.passed else 'FAIL'}  {self.campaign:<8} {self.label:<18} paper {self.paper:.3f} s, ours {ours}"


def check(campaign: str, results: Sequence[ScenarioResult]) -> list[Check]:
    """The checks of one campaign (empty when it has no tolerance or no published numbers)."""
    if campaign not in TOLERANCES:
        return []
    absolute, relative = TOLERANCES[campaign]
    out = []
    for result in results:
        paper = result.scenario.paper
        if paper is None:
            continue
        deviation = result.deviation
        ours = None if deviation is None else paper + deviation
        passed = deviation is not None and abs(deviation) <= max(absolute, relative * paper) + 1e-12
        out.append(Check(campaign, result.scenario.label, paper, ours, passed))
    return out
