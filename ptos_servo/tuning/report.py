"""Outputs of ``ptos tune``: the parameter file the controller loads, a report and figures.

The parameter file is ROS-style (``/**/controller: ros__parameters: {...}``), read back by
:meth:`PtosParams.from_yaml` (and ``--params-file`` of the controller node). The report
(markdown) compares the start (the paper's gains by default) with the tuned gains per target
(nominal and worst-case settling [s], ratio to the physical limit) and per scenario, and
states the tuning targets (:func:`goal_lines`) with PASS/FAIL.
"""

from __future__ import annotations

import math
from dataclasses import fields
from pathlib import Path

import numpy as np

from ptos_servo.core.params import YAML_NODE, PtosParams
from ptos_servo.paramfile import PARAMETERS_KEY, section_key
from ptos_servo.tuning.scenarios import Evaluation
from ptos_servo.tuning.tuner import TuneResult, tuned_names

PI = math.pi


def write_params(params: PtosParams, path: Path, comment: str = "") -> Path:
    """Write every field of ``params`` as a parameter file PtosParams.from_yaml reads."""
    import yaml

    values = {f.name: getattr(params, f.name) for f in fields(params)}
    document = {section_key(YAML_NODE): {PARAMETERS_KEY: values}}
    text = yaml.safe_dump(document, sort_keys=False)
    header = "".join(f"# {line}\n" for line in comment.splitlines())
    path.write_text(header + text, encoding="utf-8")
    return path


def _fmt(value: float, digits: int = 4) -> str:
    return "unsettled" if not math.isfinite(value) else f"{value:.{digits}f}"


def goal_lines(result: TuneResult, plant: str) -> list[str]:
    """The tuning targets, each line PASS or FAIL: the nominal settling ratio at most 1.25 at pi
    and 1.10 from 2 pi on, the worst case at least 10 % faster than the start at every
    target, and the constraints met in every scenario."""
    start, best = result.start_evaluation.by_target(), result.best_evaluation.by_target()
    lines = []
    for target, row in best.items():
        bound = 1.25 if abs(target - PI) < 1e-9 else 1.10
        ok = row["nominal_ratio"] <= bound
        lines.append(f"- nominal ratio at {target / PI:g}π ≤ {bound:.2f} ({plant}): "
                     f"{_fmt(row['nominal_ratio'], 3)} — {'PASS' if ok else 'FAIL'}")
    for target, row in best.items():
        paper = start[target]["worst_settling"]
        gain = 1.0 - row["worst_settling"] / paper if math.isfinite(paper) else math.inf
        ok = gain >= 0.10
        lines.append(f"- worst case at {target / PI:g}π ≥ 10 % faster than the start: "
                     f"{_fmt(paper)} → {_fmt(row['worst_settling'])} s "
                     f"({'n/a' if not math.isfinite(gain) else f'{100 * gain:.1f} %'}) — {'PASS' if ok else 'FAIL'}")
    feasible = bool(result.best_evaluation.feasible.all())
    lines.append(f"- constraints (overshoot ≤ 2 %, speed excess ≤ 2 %, settled) in every scenario: "
                 f"{'PASS' if feasible else 'FAIL'} (start: {'PASS' if result.start_evaluation.feasible.all() else 'FAIL'})")
    return lines


def _scenario_rows(a: Evaluation, b: Evaluation) -> list[str]:
    rows = ["| target | b_plant/b | load | delay [ms] | start t_s [s] | start ratio | start OS [%] "
            "| tuned t_s [s] | tuned ratio | tuned OS [%] |", "|" + "---|" * 10]
    for j, s in enumerate(a.scenarios):
        rows.append(
            f"| {s.target / PI:g}π | {s.plant_b / s.params.b:.2f} | {s.load:.3g} | {1e3 * s.input_delay:.2g} "
            f"| {_fmt(a.metrics.settling_time[j])} | {_fmt(a.ratio[j], 3)} | {a.metrics.overshoot_percent[j]:.2f} "
            f"| {_fmt(b.metrics.settling_time[j])} | {_fmt(b.ratio[j], 3)} | {b.metrics.overshoot_percent[j]:.2f} |")
    return rows


def write_report(result: TuneResult, plant: str, path: Path, figure: Path | None) -> Path:
    """The markdown report (and the figure, if a path is given)."""
    names = tuned_names(result.start)
    start, best = result.start_evaluation.by_target(), result.best_evaluation.by_target()
    out = [f"# ptos tune — {plant}", "",
           f"{len(result.best_evaluation.scenarios)} scenarios, {result.evaluations} evaluations "
           f"in {result.elapsed:.0f} s.", "", "## Gains", "", "| parameter | start | tuned |", "|---|---|---|"]
    out += [f"| {n} | {getattr(result.start, n):.5g} | {getattr(result.best, n):.5g} |" for n in names]
    out += [f"| k1 / k2 / J_p (derived) | {result.start.k1:.4g} / {result.start.k2:.4g} / {result.start.J_p:.4g} "
            f"| {result.best.k1:.4g} / {result.best.k2:.4g} / {result.best.J_p:.4g} |", "",
            "## Per target (settling [s], ratio to the physical limit, load included)", "",
            "| target | start nominal | tuned nominal | start worst | tuned worst | start max OS [%] | tuned max OS [%] |",
            "|---|---|---|---|---|---|---|"]
    for target in best:
        a, b = start[target], best[target]
        out.append(f"| {target / PI:g}π | {_fmt(a['nominal_settling'])} ({_fmt(a['nominal_ratio'], 3)}) "
                   f"| {_fmt(b['nominal_settling'])} ({_fmt(b['nominal_ratio'], 3)}) "
                   f"| {_fmt(a['worst_settling'])} ({_fmt(a['worst_ratio'], 3)}) "
                   f"| {_fmt(b['worst_settling'])} ({_fmt(b['worst_ratio'], 3)}) "
                   f"| {a['max_overshoot']:.2f} | {b['max_overshoot']:.2f} |")
    out += ["", "## Targets", ""] + goal_lines(result, plant)
    out += ["", "## Per scenario", ""] + _scenario_rows(result.start_evaluation, result.best_evaluation)
    if figure is not None:
        _figure(result, figure)
        out += ["", f"![settling per target]({figure.name})"]
    path.write_text("\n".join(out) + "\n", encoding="utf-8")
    return path


def _figure(result: TuneResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    start, best = result.start_evaluation.by_target(), result.best_evaluation.by_target()
    targets = list(best)
    x = np.arange(len(targets))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for offset, data, label in ((-0.2, start, "start (paper)"), (0.2, best, "tuned")):
        ax1.bar(x + offset, [data[t]["nominal_ratio"] for t in targets], 0.18, label=f"{label}, nominal")
        ax1.bar(x + offset, [data[t]["worst_ratio"] - data[t]["nominal_ratio"] for t in targets], 0.18,
                bottom=[data[t]["nominal_ratio"] for t in targets], alpha=0.35, label=f"{label}, worst case")
    ax1.axhline(1.0, color="k", lw=0.8)
    ax1.set_xticks(x, [f"{t / PI:g}π" for t in targets])
    ax1.set_ylabel("settling / physical limit")
    ax1.legend(fontsize=7)
    ax1.set_title("settling ratio per target")
    ev = [result.start_evaluation, result.best_evaluation]
    for e, label in zip(ev, ("start", "tuned")):
        ax2.scatter(e.ratio, e.metrics.overshoot_percent, s=12, label=label)
    ax2.axhline(2.0, color="r", lw=0.8, ls="--")
    ax2.set_xlabel("settling / physical limit")
    ax2.set_ylabel("overshoot [%]")
    ax2.set_title("every scenario")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
