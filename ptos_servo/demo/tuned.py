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

Every settling number comes from the recorded bags (as ``ptos analyze`` measures them); the
robustness numbers are offline (no ROS).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

from ptos_servo.analysis.figures import pi_label
from ptos_servo.core import paper
from ptos_servo.core.params import PtosParams
from ptos_servo.demo.report import ScenarioResult, format_cell

#: The tuned parameter file (``config/``) and the gains the campaign takes from it.
TUNED_FILE = "ptos_tuned_pmsm.yaml"
TUNED_GAINS = ("zeta", "y_l", "alpha", "omega_o")
#: The two gain sets, in report order.
GAIN_SETS = ("paper", "tuned")
#: Robustness study of the report: draws and seed (``ptos robustness --n 100 --seed 1``).
ROBUSTNESS_N = 100
ROBUSTNESS_SEED = 1
#: The percentile rows of the robustness table: (metric of Study.table(), label, scale).
ROBUSTNESS_ROWS = (("settling_time_s", "settling time [s]", 1.0),
                   ("settling_ratio", "settling ratio (load-aware limit)", 1.0),
                   ("overshoot_percent", "overshoot [%]", 1.0),
                   ("steady_state_error_rad", "steady-state error [mrad]", 1e3))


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


def _key(result: ScenarioResult) -> tuple[str, str]:
    """(experiment and target, gain set) of a run, from its name ``tuned_<exp>_<m>pi_<gains>``."""
    _, experiment, target, gains = result.scenario.name.split("_")
    return f"{experiment}_{target}", gains


def comparison(results: Sequence[ScenarioResult]) -> list[dict[str, Any]]:
    """Per experiment and target: the first move's settling [s], overshoot [%], limit [s] and
    ratio for each gain set, and tuned ÷ paper settling (None where not defined)."""
    rows: dict[str, dict[str, Any]] = {}
    for result in results:
        where, gains = _key(result)
        row = rows.setdefault(where, {"run": where, "plant": result.scenario.plant,
                                      "label": result.scenario.label.split(",")[0]})
        move = result.first
        row[gains] = None if move is None else {
            "settling_time": _finite(move.settling_time), "overshoot": _finite(move.overshoot),
            "limit": _finite(move.limit), "ratio": _finite(move.ratio)}
    for row in rows.values():
        a, b = row.get("paper"), row.get("tuned")
        t_paper, t_tuned = (a or {}).get("settling_time"), (b or {}).get("settling_time")
        row["tuned_over_paper"] = t_tuned / t_paper if t_paper is not None and t_tuned is not None else None
    return list(rows.values())


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def comparison_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The side-by-side markdown table of :func:`comparison`."""
    lines = ["| run | paper: settling [s] | overshoot [%] | ratio | tuned: settling [s] | overshoot [%] "
             "| ratio | limit [s] | tuned ÷ paper |", "|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        cells = []
        for gains in GAIN_SETS:
            m = row.get(gains) or {}
            cells += [format_cell(m.get("settling_time")), format_cell(m.get("overshoot"), 2),
                      format_cell(m.get("ratio"), 3)]
        limit = (row.get("paper") or row.get("tuned") or {}).get("limit")
        lines.append(f"| {row['label']} | " + " | ".join(cells)
                     + f" | {format_cell(limit)} | {format_cell(row['tuned_over_paper'], 3)} |")
    return lines


def robustness(n: int | None = None, seed: int = ROBUSTNESS_SEED,
               base_dir: Path | None = None) -> dict[str, Any]:
    """``ptos robustness --n N --seed S`` on the PMSM for both gain sets (N default
    :data:`ROBUSTNESS_N`): percentile tables, JSON-ready (None where not defined)."""
    from ptos_servo.analysis.moves import finite_or_none
    from ptos_servo.tuning.robustness import run_study

    n = ROBUSTNESS_N if n is None else n
    sets = {"paper": paper_params(base_dir), "tuned": tuned_params(base_dir)}
    tables = {name: run_study(n, params, "pmsm", seed).table() for name, params in sets.items()}
    return {"n": n, "seed": seed, "plant": "pmsm",
            "percentiles": {name: {metric: {k: finite_or_none(v) for k, v in row.items()}
                                   for metric, row in table.items()} for name, table in tables.items()}}


def _cell(value: float | None, scale: float) -> str:
    return "–" if value is None else f"{scale * value:.3g}"


def robustness_lines(study: Mapping[str, Any]) -> list[str]:
    """The robustness table (p50 / p95 / max per metric, both gain sets)."""
    lines = [f"`ptos robustness --n {study['n']} --seed {study['seed']}` on the PMSM (batch simulator: "
             "target ∈ {π…16π}, b_plant/b ~ U[0.75, 1.25], opposing load ~ U[0, rated], encoder noise "
             "σ ~ U[0, 2 counts], delay ~ U[0, 0.7 ms]; `ptos robustness --n 400` for the full study):", "",
             "| metric | paper p50 / p95 / max | tuned p50 / p95 / max |", "|---|---|---|"]
    tables = study["percentiles"]
    for metric, label, scale in ROBUSTNESS_ROWS:
        cells = [" / ".join(_cell(tables[g][metric][p], scale) for p in ("p50", "p95", "max"))
                 for g in GAIN_SETS]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def sections(results: Sequence[ScenarioResult], robustness_study: Mapping[str, Any] | None = None
             ) -> tuple[list[str], dict[str, Any]]:
    """The report's extra markdown and summary.json entries: comparison and robustness."""
    rows = comparison(results)
    study = robustness_study if robustness_study is not None else robustness()
    lines = ["## Paper's gains beside the tuned ones", "",
             "First move of each run (Fig. 9: the move out); ratio = settling ÷ the physical limit "
             "(minimum time into ±2 % with |u| ≤ u_max on the run's plant).", "",
             *comparison_lines(rows), "", "## Robustness", "", *robustness_lines(study), ""]
    return lines, {"comparison": rows, "robustness": study}
