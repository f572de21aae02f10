"""The paper's experiments as data: which runs make up each campaign of ``ptos demo``.

A :class:`Scenario` is one run of the closed loop over ROS: a plant, a set-point sequence,
and overrides of the controller's and the simulator's parameters (ROS parameter names, SI
units). A :class:`Campaign` groups the runs of one table or figure of Cheng & Hu (2014)
with the published numbers they are compared against (:mod:`ptos_servo.core.paper`).
No ROS here: the runner turns a scenario into parameter files and processes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

from ptos_servo.analysis.figures import pi_label
from ptos_servo.core import paper
from ptos_servo.demo import tuned as t

@dataclass(frozen=True)
class Scenario:
    """One closed-loop run.

    Attributes:
        name: file-safe identifier, unique within the campaign (bag and figure names).
        label: legend text, e.g. ``"4π, v_m=100"``.
        plant: ``"double_integrator"`` (the paper's simulation plant (1)) or ``"pmsm"`` (22).
        targets: set-points [rad], each held for ``hold`` [s], after a first hold at rest
            (0 rad, as long), so every node is up and recording before the first move.
        hold: time each set-point is held [s].
        controller: overrides of the controller node's parameters (e.g. ``v_max``, ``b``).
        simulator: overrides of the simulator node's parameters (e.g. ``load_torque``).
        paper: the published settling time of the first move [s], if any.
    """

    name: str
    label: str
    plant: str
    targets: tuple[float, ...]
    hold: float
    controller: Mapping[str, float] = field(default_factory=dict)
    simulator: Mapping[str, float] = field(default_factory=dict)
    paper: float | None = None

    @property
    def setpoint_sequence(self) -> tuple[float, ...]:
        """The full sequence sent to ``ptos setpoint --sequence``: rest at 0, then targets."""
        return (0.0, *self.targets)

    @property
    def duration(self) -> float:
        """Simulated length of the run [s]."""
        return self.hold * len(self.setpoint_sequence)


@dataclass(frozen=True)
class Campaign:
    """The runs reproducing one table or figure of the paper."""

    name: str
    title: str
    scenarios: tuple[Scenario, ...]
    #: What the paper's numbers are (shown in the report).
    reference: str


def _vm_label(v_max: float) -> str:
    return "no limit" if math.isinf(v_max) else f"v_m={v_max:g}"


#: Speed limits of Figs. 11–12 [rad/s] (inf: none).
SPEED_LIMITS_FIG11_12: tuple[float, ...] = (math.inf, 100.0, 60.0)


def table2() -> Campaign:
    """Table 2: the double integrator, 2π…16π, without limit and with v_m = 100 rad/s."""
    runs = []
    for multiple in (2, 4, 8, 16):
        theta = paper.target_of(multiple)
        for v_max, published in ((math.inf, paper.TABLE2_PTOS), (paper.TABLE2_V_MAX, paper.TABLE2_PTOS_VM100)):
            suffix = "" if math.isinf(v_max) else f"_vm{v_max:g}"
            runs.append(Scenario(
                name=f"table2_{multiple}pi{suffix}", label=f"{pi_label(theta)}, {_vm_label(v_max)}",
                plant="double_integrator", targets=(theta,), hold=0.2 + 1.3 * (published[multiple] or 0.2),
                controller={"v_max": v_max}, paper=published[multiple]))
    return Campaign("table2", "Table 2: settling times on the double integrator", tuple(runs),
                    "simulation on the nominal double integrator (Table 2)")


def fig9() -> Campaign:
    """Fig. 9: π, 2π, 4π square-wave moves on the PMSM, no load (experiment)."""
    runs = tuple(
        Scenario(name=f"fig9_{m}pi", label=pi_label(paper.target_of(m)), plant="pmsm",
                 targets=(paper.target_of(m), 0.0), hold=0.4, paper=paper.FIG9_SETTLING[m])
        for m in paper.FIG9_SETTLING)
    return Campaign("fig9", "Fig. 9: square-wave moves on the PMSM, no load", runs,
                    "experiment on the 60CB020C rig (Fig. 9)")


def fig10() -> Campaign:
    """Fig. 10: 2π under several load torques up to rated."""
    loads = (0.0, 0.1, 0.24, paper.RATED_TORQUE)
    runs = tuple(
        Scenario(name=f"fig10_TL{tl:g}", label=f"2π, T_L={tl:g} N·m", plant="pmsm",
                 targets=(paper.target_of(2),), hold=0.4, simulator={"load_torque": tl})
        for tl in loads)
    return Campaign("fig10", "Fig. 10: 2π under load torques up to rated (PMSM)", runs,
                    "experiment (Fig. 10); the paper gives curves, not numbers")


def fig11_12() -> Campaign:
    """Figs. 11–12: 4π with T_L = 0.1 and 0.24 N·m and several v_m.

    The paper does not list its v_m; a 4π move peaks near 140 rad/s, so the limits are
    chosen below that (each one active): none, 100 and 60 rad/s.
    """
    runs = []
    for tl in (0.1, 0.24):
        for v_max in SPEED_LIMITS_FIG11_12:
            suffix = "inf" if math.isinf(v_max) else f"{v_max:g}"
            runs.append(Scenario(
                name=f"fig11_12_TL{tl:g}_vm{suffix}", label=f"4π, T_L={tl:g}, {_vm_label(v_max)}",
                plant="pmsm", targets=(paper.target_of(4),), hold=0.5,
                controller={"v_max": v_max}, simulator={"load_torque": tl}))
    return Campaign("fig11_12", "Figs. 11–12: 4π under load with speed limits (PMSM)", tuple(runs),
                    "experiment (Figs. 11–12); curves, not numbers")


def fig14() -> Campaign:
    """Fig. 14: π, T_L = 0.1 N·m, the controller's b at 840, 1120, 1400 (motor unchanged)."""
    runs = tuple(
        Scenario(name=f"fig14_b{b:g}", label=f"π, b={b:g}", plant="pmsm",
                 targets=(paper.target_of(1),), hold=0.4,
                 controller={"b": b}, simulator={"load_torque": 0.1})
        for b in (840.0, 1120.0, 1400.0))
    return Campaign("fig14", "Fig. 14: π with the controller's b off by ±25 % (PMSM, T_L = 0.1 N·m)",
                    runs, "experiment (Fig. 14); curves, not numbers")


def tuned() -> Campaign:
    """The paper's gains beside ``ptos tune``'s on Table 2's targets and Fig. 9's moves
    (:mod:`ptos_servo.demo.tuned`; the tuned gains from ``config/ptos_tuned_pmsm.yaml``)."""
    gains = {"paper": t.gain_overrides(t.paper_params()), "tuned": t.gain_overrides(t.tuned_params())}
    return Campaign("tuned", "Paper's gains vs tuned gains (ptos tune): Table 2 and Fig. 9 targets",
                    tuple(Scenario(**run) for run in t.runs(gains)),
                    "Table 2 (simulation) and Fig. 9 (experiment); the tuned gains are not the paper's")


def all_campaigns() -> dict[str, Campaign]:
    """Every campaign of the demo, by name, in run order (``tuned`` only on request, see
    ``cli/demo.py``)."""
    return {c.name: c for c in (table2(), fig9(), fig10(), fig11_12(), fig14(), tuned())}
