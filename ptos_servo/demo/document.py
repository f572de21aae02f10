"""Write a demo's documents: per campaign ``report.md`` + ``summary.json`` + figures, and
the index ``<out>/report.md`` with the main table (Table 2 and Fig. 9 beside the paper)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Sequence

from ptos_servo.demo.campaigns import Campaign
from ptos_servo.demo.checks import Check
from ptos_servo.demo.report import (ScenarioResult, format_cell, markdown_table, summary_entry,
                                    write_campaign_figures)
from ptos_servo.demo.tuned_report import sections

ASSUMPTIONS = """\
* Controller: the paper's values (`config/ptos_paper.yaml`): b = 1120, u_max = 1.5 A,
  ζ = 0.8, y_l = 1.2 rad, α = 0.95, T = 2 ms, ω_o = 110 rad/s, k_p = 0.1; the extended state
  observer designed on the exact zero-order-hold model of the sampled plant.
* Plants: Table 2 on the double integrator (1); the figures on the PMSM (22) with its
  20 kHz current loops (Table 1 gains, per-sample PID), SVPWM limit V_dc/√3 and a 10 000
  count/rev encoder. Electrical parameters the paper does not give are ASSUMED: R_s = 5.8 Ω,
  L_d = L_q = 11 mH, ψ = k_t/(1.5 p), V_dc = 311 V (`config/pmsm_60cb020c.yaml`).
* Settling time: from the set-point change until |y − r| stays within 2 % of the move.
  Limit: the minimum time to enter and stay in that band from rest with |u| ≤ u_max (and
  |v| ≤ v_max where the run has a speed limit); ratio = settling / limit.
* Every number is measured from the recorded bag, as `ptos analyze` measures it.
"""


def extra_sections(campaign: Campaign, results: Sequence[ScenarioResult]) -> tuple[list[str], dict[str, Any]]:
    """A campaign's own report sections and summary entries (the ``tuned`` campaign's
    comparison and robustness, :mod:`ptos_servo.demo.tuned_report`); none for the others."""
    if campaign.name != "tuned":
        return [], {}
    return sections(results)


def write_campaign(campaign: Campaign, results: Sequence[ScenarioResult], checks: Sequence[Check],
                   folder: Path, mode: str) -> dict[str, Any]:
    """Write the campaign's figures, ``report.md`` and ``summary.json``; return the summary."""
    figures = write_campaign_figures(campaign, results, folder)
    extra_lines, extra = extra_sections(campaign, results)
    summary = {
        "campaign": campaign.name,
        "title": campaign.title,
        "mode": mode,
        "reference": campaign.reference,
        "figures": [p.name for p in figures],
        "runs": [summary_entry(r, folder) for r in results],
        "checks": [{"label": c.label, "paper": c.paper, "ours": c.ours, "passed": c.passed} for c in checks],
        **extra,
    }
    (folder / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n",
                                         encoding="utf-8")
    lines = [f"# {campaign.title}", "", f"Paper: {campaign.reference}. Mode: {mode}.", "",
             *markdown_table(results), "", *extra_lines]
    if checks:
        lines += ["## Checks against the paper", "", *[f"* {c.line()}" for c in checks], ""]
    lines += ["## Figures", "", *[f"![{p.stem}]({p.name})" for p in figures], "",
              "## Assumptions", "", ASSUMPTIONS]
    (folder / "report.md").write_text("\n".join(lines), encoding="utf-8")
    return summary


def _by_name(summaries: dict[str, Any], campaign: str) -> dict[str, dict[str, Any]]:
    return {run["name"]: run for run in summaries.get(campaign, {}).get("runs", [])}


def _first(run: dict[str, Any] | None, key: str) -> float | None:
    if not run or not run["moves"]:
        return None
    return run["moves"][0][key]


def main_table(summaries: dict[str, Any]) -> list[str]:
    """Table 2 and Fig. 9 of this run beside the paper (markdown lines)."""
    lines: list[str] = []
    table2 = _by_name(summaries, "table2")
    if table2:
        lines += ["Table 2 — double integrator, settling time [s] into ±2 %:", "",
                  "| target | paper | this run | limit | ratio | paper v_m=100 | this run v_m=100 | limit v_m=100 | ratio v_m=100 |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for multiple in (2, 4, 8, 16):
            free, vm = table2.get(f"table2_{multiple}pi"), table2.get(f"table2_{multiple}pi_vm100")
            cells = []
            for run in (free, vm):
                cells += [format_cell(run["paper_settling_time"] if run else None, 3), format_cell(_first(run, "settling_time")),
                          format_cell(_first(run, "limit")), format_cell(_first(run, "ratio"), 3)]
            lines.append(f"| {multiple}π | " + " | ".join(cells) + " |")
        lines.append("")
    fig9 = summaries.get("fig9", {}).get("runs", [])
    if fig9:
        lines += ["Fig. 9 — PMSM, no load, settling time [s] of the move out and back:", "",
                  "| target | paper | this run | overshoot [%] | limit | ratio | return move |",
                  "|---|---|---|---|---|---|---|"]
        for run in fig9:
            back = run["moves"][1]["settling_time"] if len(run["moves"]) > 1 else None
            lines.append(f"| {run['label']} | {format_cell(run['paper_settling_time'], 3)} | "
                         f"{format_cell(_first(run, 'settling_time'))} | {format_cell(_first(run, 'overshoot'), 2)} | "
                         f"{format_cell(_first(run, 'limit'))} | {format_cell(_first(run, 'ratio'), 3)} | {format_cell(back)} |")
        lines.append("")
    return lines


def write_index(out: Path, summaries: dict[str, Any], checks: Sequence[Check], mode: str,
                wall_time: float) -> Path:
    """Write ``<out>/report.md``: main table, checks, links to each campaign's report."""
    lines = [f"# ptos demo — {time.strftime('%Y-%m-%d %H:%M')}", "",
             f"Mode: {mode}; {sum(len(s['runs']) for s in summaries.values())} runs in "
             f"{wall_time:.0f} s of wall time.", "", "## Main table", "", *main_table(summaries),
             "## Checks against the paper", "",
             *([f"* {c.line()}" for c in checks] or ["* (no campaign with published numbers ran)"]), "",
             "## Campaigns", ""]
    for name, summary in summaries.items():
        lines.append(f"* [{summary['title']}]({name}/report.md) — {len(summary['runs'])} runs, "
                     f"figures: {', '.join(summary['figures'])}")
    lines += ["", "## Assumptions", "", ASSUMPTIONS]
    path = out / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
