"""The report sections of the ``tuned`` campaign (:mod:`ptos_servo.demo.tuned`): the
side-by-side table of the paper's and the tuned gains per target, and the Monte-Carlo
percentiles of ``ptos robustness`` for both gain sets.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

from ptos_servo.demo.report import ScenarioResult, format_cell
from ptos_servo.demo.tuned import GAIN_SETS, paper_params, tuned_params

#: Robustness study of the report: draws and seed (``ptos robustness --n 100 --seed 1``).
ROBUSTNESS_N = 100
ROBUSTNESS_SEED = 1
#: The percentile rows of the robustness table: (metric of Study.table(), label, scale).
ROBUSTNESS_ROWS = (("settling_time_s", "settling time [s]", 1.0),
                   ("settling_ratio", "settling ratio (load-aware limit)", 1.0),
                   ("overshoot_percent", "overshoot [%]", 1.0),
                   ("steady_state_error_rad", "steady-state error [mrad]", 1e3))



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
