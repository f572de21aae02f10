"""``ptos demo --only tuned`` (#13.6): the paper's gains beside ``ptos tune``'s.

The campaign's runs, the tuned parameter file, the side-by-side comparison and the robustness
section (pure, with a small study), and a short variant over ROS (Fig. 9's π move with both
gain sets) through the same runner and report writer as the demo.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest

from ptos_servo.analysis.moves import Move
from ptos_servo.cli.demo import ON_REQUEST
from ptos_servo.core import paper
from ptos_servo.core.params import PtosParams
from ptos_servo.demo import tuned, tuned_report
from ptos_servo.demo.campaigns import Campaign, all_campaigns
from ptos_servo.demo.report import ScenarioResult
from ptos_servo.demo.runner import scenario_parameters
from ptos_servo.paramfile import node_parameters

PI = math.pi


def test_tuned_file_is_a_controller_file_with_other_gains() -> None:
    """config/ptos_tuned_pmsm.yaml: what ptos tune wrote (every PtosParams field), read back by
    PtosParams.from_yaml; the tuned set of doc/tuning.md (0.62 / 0.060 / 0.59 / 303)."""
    p, ref = tuned.tuned_params(), tuned.paper_params()
    assert (round(p.zeta, 2), round(p.y_l, 3), round(p.alpha, 2), round(p.omega_o)) == (0.62, 0.060, 0.59, 303)
    assert ref == PtosParams()  # the paper's file holds the defaults
    for name in ("b", "u_max", "T", "k_p", "v_max", "observer"):
        assert getattr(p, name) == getattr(ref, name), name
    assert "ptos tune --plant pmsm" in (Path(__file__).parent.parent / "config" / tuned.TUNED_FILE).read_text()


def test_campaign_runs_table2_and_fig9_with_both_gain_sets() -> None:
    campaign = all_campaigns()["tuned"]
    assert "tuned" in ON_REQUEST  # not in the default `ptos demo` (make demo)
    runs = campaign.scenarios
    assert len(runs) == 2 * (4 + 3) and len({s.name for s in runs}) == len(runs)
    table2 = [s for s in runs if s.plant == "double_integrator"]
    assert [s.targets for s in table2[::2]] == [(paper.target_of(m),) for m in (2, 4, 8, 16)]
    assert all(math.isinf(s.controller["v_max"]) for s in table2)
    fig9 = [s for s in runs if s.plant == "pmsm"]
    assert [s.targets for s in fig9[::2]] == [(paper.target_of(m), 0.0) for m in (1, 2, 4)]
    tuned_gains = tuned.gain_overrides(tuned.tuned_params())
    for s in runs:
        controller = node_parameters(scenario_parameters(s), "controller")
        expected = tuned_gains if s.name.endswith("_tuned") else tuned.gain_overrides(PtosParams())
        assert {k: controller[k] for k in tuned.TUNED_GAINS} == expected, s.name
        assert (s.paper is None) == s.name.endswith("_tuned")
        assert s.hold > 1.2 * (s.paper or 0.2)


def _result(scenario, settling: float, overshoot: float, limit: float) -> ScenarioResult:
    move = Move(start=0.4, end=0.8, y0=0.0, target=scenario.targets[0], settling_time=settling,
                overshoot=overshoot, steady_state_error=0.0, peak_speed=1.0, speed_excess=0.0,
                saturation=0.0, limit=limit, ratio=settling / limit)
    return ScenarioResult(scenario, Path("bag"), run=None, moves=(move,), wall_time=1.0)  # type: ignore[arg-type]


def test_sections_put_the_gain_sets_side_by_side_with_robustness() -> None:
    runs = all_campaigns()["tuned"].scenarios
    results = [_result(runs[0], 0.130, 0.5, 0.106), _result(runs[1], 0.120, 1.5, 0.106),
               _result(runs[8], 0.103, 0.7, 0.075), replace(_result(runs[9], 0.1, 0.0, 0.075), moves=())]
    study = tuned_report.robustness(n=4, seed=3)
    assert study == tuned_report.robustness(n=4, seed=3)  # seeded: the same numbers
    lines, summary = tuned_report.sections(results, study)
    rows = {r["run"]: r for r in summary["comparison"]}
    assert rows["table2_2pi"]["tuned_over_paper"] == pytest.approx(0.120 / 0.130)
    assert rows["table2_2pi"]["tuned"]["ratio"] == pytest.approx(0.120 / 0.106)
    assert rows["fig9_1pi"]["tuned"] is None and rows["fig9_1pi"]["tuned_over_paper"] is None
    text = "\n".join(lines)
    assert "| 2π DI | 0.1300 | 0.50 | 1.226 | 0.1200 | 1.50 | 1.132 | 0.1060 | 0.923 |" in text
    assert "| π PMSM | 0.1030 | 0.70 | 1.373 | – | – | – | 0.0750 | – |" in text
    assert "--n 4 --seed 3" in text and "| overshoot [%] |" in text
    assert set(summary["robustness"]["percentiles"]) == {"paper", "tuned"}
    json.dumps(summary, allow_nan=False)  # summary.json-ready


@pytest.mark.ros
def test_short_tuned_campaign_over_ros(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Fig. 9's π move with both gain sets over ROS, reported as the demo reports it."""
    from ptos_servo.demo.document import write_campaign
    from ptos_servo.demo.report import scenario_result
    from ptos_servo.demo.runner import run_scenario

    full = all_campaigns()["tuned"]
    short = Campaign(full.name, full.title, tuple(s for s in full.scenarios if "fig9_1pi" in s.name),
                     full.reference)
    monkeypatch.setattr(tuned_report, "ROBUSTNESS_N", 6)
    results = []
    for scenario in short.scenarios:
        ran = run_scenario(scenario, tmp_path, timeout=300)
        results.append(scenario_result(scenario, ran.bag, ran.wall_time))
    summary = write_campaign(short, results, [], tmp_path, "lockstep")
    (row,) = summary["comparison"]
    for gains in ("paper", "tuned"):
        assert row[gains]["overshoot"] <= 2.0 and 1.0 < row[gains]["ratio"] < 1.6, row
    assert row["paper"]["settling_time"] == pytest.approx(paper.FIG9_SETTLING[1], rel=0.10)
    assert summary["robustness"]["n"] == 6
    report = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "Paper's gains beside the tuned ones" in report and "## Robustness" in report
    assert json.loads((tmp_path / "summary.json").read_text())["comparison"] == summary["comparison"]
