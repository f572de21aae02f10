"""The ``tuned`` campaign of ``ptos demo``: the paper's gains beside ``ptos tune``'s.

Runs Table 2's targets (double integrator (1), 2π…16π, no speed limit) and Fig. 9's moves
(PMSM (22), π, 2π, 4π out and back, no load) once with the paper's gains
(``config/ptos_paper.yaml``) and once with the tuned ones (``config/ptos_tuned_pmsm.yaml``,
written by ``ptos tune --plant pmsm``: ζ, y_l, α, ω_o). Its report adds to the per-move table

* a side-by-side table per target: settling time [s], overshoot [%] and ratio to the physical
  limit (:mod:`ptos_servo.core.limits`: the minimum time into ±2 % with |u| ≤ u_max) of the
  first move, paper's gains | tuned gains, and tuned ÷ paper settling;
* the Monte-Carlo percentiles of ``ptos robustness`` (:mod:`ptos_servo.tuning.robustness`,
  batch simulator on the PMSM) for both gain sets, with a small N so the demo stays fast
  (:data:`ROBUSTNESS_N`; doc/tuning.md quotes N = 400).

This module defines the gain sets and the runs; :mod:`ptos_servo.demo.tuned_report` writes
the report sections. Every settling number comes from the recorded bags (as ``ptos analyze``
measures them); the robustness numbers are offline (no ROS).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

from ptos_servo.analysis.figures import pi_label
from ptos_servo.core import paper
from ptos_servo.core.params import PtosParams

#: The tuned parameter file (``config/``) and the gains the campaign takes from it.
TUNED_FILE = "ptos_tuned_pmsm.yaml"
TUNED_GAINS = ("zeta", "y_l", "alpha", "omega_o")
#: The two gain sets, in report order.
GAIN_SETS = ("paper", "tuned")
def tuned_params(base_dir: Path | None = None) -> PtosParams:
    """The tuned controller of ``config/ptos_tuned_pmsm.yaml``."""
    from ptos_servo.workspace import config_dir

    return PtosParams.from_yaml((base_dir or config_dir()) / TUNED_FILE)


def paper_params(base_dir: Path | None = None) -> PtosParams:
    """The paper's controller of ``config/ptos_paper.yaml``."""
    from ptos_servo.workspace import config_dir

    return PtosParams.from_yaml((base_dir or config_dir()) / "ptos_paper.yaml")


def gain_overrides(params: PtosParams) -> dict[str, float]:
    """The controller overrides of a gain set (the tuned fields)."""
    return {name: float(getattr(params, name)) for name in TUNED_GAINS}


def runs(gains: Mapping[str, Mapping[str, float]]) -> list[dict[str, Any]]:
    """The campaign's runs as keyword arguments of :class:`~ptos_servo.demo.campaigns.Scenario`:
    Table 2's targets then Fig. 9's, each with every gain set of ``gains`` (name -> overrides)."""
    out: list[dict[str, Any]] = []
    for multiple in (2, 4, 8, 16):
        theta, published = paper.target_of(multiple), paper.TABLE2_PTOS[multiple]
        for name, overrides in gains.items():
            out.append(dict(name=f"tuned_table2_{multiple}pi_{name}", label=f"{pi_label(theta)} DI, {name}",
                            plant="double_integrator", targets=(theta,), hold=0.2 + 1.3 * (published or 0.2),
                            controller={**overrides, "v_max": math.inf},
                            paper=published if name == "paper" else None))
    for multiple, published in paper.FIG9_SETTLING.items():
        theta = paper.target_of(multiple)
        for name, overrides in gains.items():
            out.append(dict(name=f"tuned_fig9_{multiple}pi_{name}", label=f"{pi_label(theta)} PMSM, {name}",
                            plant="pmsm", targets=(theta, 0.0), hold=0.4, controller=dict(overrides),
                            paper=published if name == "paper" else None))
    return out
