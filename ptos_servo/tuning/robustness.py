"""``ptos robustness``: a Monte-Carlo study of the loop with the batch simulator.

N scenarios drawn from ``numpy.random.default_rng(seed)``: target uniform over
{pi, 2pi, 4pi, 8pi, 16pi}, b_plant/b ~ U[0.75, 1.25], an opposing load ~ U[0, rated]
(0.64 N m on the PMSM, 0.9 A on the double integrator), encoder noise std ~ U[0, 2 counts]
(seeded per scenario) on the rig's encoder, input delay ~ U[0, 0.7 ms]. Percentiles
(5, 50, 95, 99, max) of settling time, settling ratio to the physical limit (load included,
:func:`~ptos_servo.core.limits.band_entry_time` with the load), overshoot,
steady-state error and speed excess; histograms. The report has no wall-clock content, so
the same seed and parameters give the same report, byte for byte.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ptos_servo.closedloop.batch_loop import Scenario, simulate_batch
from ptos_servo.core.params import PtosParams
from ptos_servo.tuning.scenarios import MEASURED_LATENCY, RATED_D, RATED_TORQUE, limits

PI = math.pi
TARGETS = (PI, 2 * PI, 4 * PI, 8 * PI, 16 * PI)
PERCENTILES = (5, 50, 95, 99, 100)
COUNTS = 10000


@dataclass(frozen=True)
class Study:
    """Draws, metrics and the percentile table of one Monte-Carlo study."""

    scenarios: tuple[Scenario, ...]
    values: dict[str, np.ndarray]

    def table(self) -> dict[str, dict[str, float]]:
        """{metric: {"p5": ..., ..., "max": ..., "unsettled": count}} (NaN-free percentiles)."""
        out: dict[str, dict[str, float]] = {}
        for name, v in self.values.items():
            finite = v[np.isfinite(v)]
            row = {("max" if p == 100 else f"p{p}"): float(np.percentile(finite, p)) if finite.size else math.nan
                   for p in PERCENTILES}
            row["not_finite"] = int(v.size - finite.size)
            out[name] = row
        return out


def draw(n: int, params: PtosParams, plant: str, seed: int) -> list[Scenario]:
    """The N random scenarios of a study."""
    rng = np.random.default_rng(seed)
    rated = RATED_TORQUE if plant == "pmsm" else -RATED_D
    count = 2.0 * math.pi / COUNTS
    targets = rng.choice(np.array(TARGETS), n)
    ratios = rng.uniform(0.75, 1.25, n)
    loads = rng.uniform(0.0, 1.0, n) * rated
    noise = rng.uniform(0.0, 2.0 * count, n)
    delays = rng.uniform(0.0, MEASURED_LATENCY, n)
    seeds = rng.integers(0, 2**31 - 1, n)
    return [Scenario(target=float(targets[j]), params=params, b_plant=float(params.b * ratios[j]),
                     load=float(loads[j]), counts_per_rev=COUNTS, noise_std=float(noise[j]),
                     seed=int(seeds[j]), input_delay=float(delays[j])) for j in range(n)]


def run_study(n: int, params: PtosParams, plant: str = "pmsm", seed: int = 0) -> Study:
    """Draw and simulate the study (metrics only)."""
    scenarios = draw(n, params, plant, seed)
    limit = limits(scenarios, plant)
    m = simulate_batch(scenarios, 1.8 * float(limit.max()) + 0.15, plant, record=False).metrics
    values = {
        "settling_time_s": m.settling_time,
        "settling_ratio": m.settling_time / limit,
        "overshoot_percent": m.overshoot_percent,
        "steady_state_error_rad": m.steady_state_error,
        "speed_excess_percent": m.speed_excess_percent,
    }
    return Study(tuple(scenarios), values)


def write_report(study: Study, params: PtosParams, plant: str, seed: int, out_dir: Path) -> Path:
    """report.md, report.json and histograms.png in ``out_dir``; returns the markdown path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    table = study.table()
    (out_dir / "report.json").write_text(json.dumps(
        {"plant": plant, "seed": seed, "n": len(study.scenarios), "params": repr(params), "percentiles": table},
        indent=2, sort_keys=True) + "\n", encoding="utf-8")
    heads = [("max" if p == 100 else f"p{p}") for p in PERCENTILES]
    lines = [f"# ptos robustness — {plant}, n = {len(study.scenarios)}, seed = {seed}", "",
             f"Controller: `{params!r}`", "",
             "Draws: target ∈ {π, 2π, 4π, 8π, 16π}, b_plant/b ~ U[0.75, 1.25], opposing load ~ U[0, rated], "
             "encoder noise σ ~ U[0, 2 counts] on 10 000 counts/rev, input delay ~ U[0, 0.7 ms].", "",
             "| metric | " + " | ".join(heads) + " | not finite |", "|---" * (len(heads) + 2) + "|"]
    for name, row in table.items():
        lines.append(f"| {name} | " + " | ".join(f"{row[h]:.4g}" for h in heads) + f" | {row['not_finite']} |")
    fig_path = out_dir / "histograms.png"
    _histograms(study, fig_path)
    lines += ["", f"![histograms]({fig_path.name})"]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _histograms(study: Study, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(study.values), figsize=(16, 3.2))
    for ax, (name, v) in zip(axes, study.values.items()):
        ax.hist(v[np.isfinite(v)], bins=40)
        ax.set_title(name, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100, metadata={"Software": None})
    plt.close(fig)
