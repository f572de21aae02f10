"""``ptos demo``: the campaign definitions, the checks, and one campaign end to end over ROS."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import cli_helpers
import pytest

from ptos_servo.analysis.moves import Move
from ptos_servo.core import paper
from ptos_servo.demo.campaigns import all_campaigns
from ptos_servo.demo.checks import check
from ptos_servo.demo.report import ScenarioResult
from ptos_servo.demo.runner import run_command, scenario_parameters
from ptos_servo.paramfile import node_parameters

PTOS = [sys.executable, "-m", "ptos_servo.cli.main"]


def test_campaigns_cover_the_paper() -> None:
    campaigns = all_campaigns()
    assert list(campaigns) == ["table2", "fig9", "fig10", "fig11_12", "fig14", "tuned"]
    table2 = campaigns["table2"].scenarios
    assert [s.paper for s in table2] == [paper.TABLE2_PTOS[2], paper.TABLE2_PTOS_VM100[2],
                                        paper.TABLE2_PTOS[4], paper.TABLE2_PTOS_VM100[4],
                                        paper.TABLE2_PTOS[8], paper.TABLE2_PTOS_VM100[8],
                                        paper.TABLE2_PTOS[16], paper.TABLE2_PTOS_VM100[16]]
    assert all(s.plant == "double_integrator" for s in table2)
    assert all(s.plant == "pmsm" for c in list(campaigns.values())[1:5] for s in c.scenarios)
    assert max(s.simulator.get("load_torque", 0.0) for s in campaigns["fig10"].scenarios) == paper.RATED_TORQUE
    assert sorted(s.controller["b"] for s in campaigns["fig14"].scenarios) == [840.0, 1120.0, 1400.0]
    for campaign in campaigns.values():
        names = [s.name for s in campaign.scenarios]
        assert len(set(names)) == len(names)
        for s in campaign.scenarios:  # every move has time to settle, with margin
            assert s.hold > 1.2 * (s.paper or 0.2)


def test_scenario_parameters_override_the_paper_values() -> None:
    scenario = next(s for s in all_campaigns()["fig11_12"].scenarios
                    if s.simulator["load_torque"] == 0.24 and s.controller["v_max"] == 60.0)
    document = scenario_parameters(scenario)
    controller = node_parameters(document, "controller")
    simulator = node_parameters(document, "simulator")
    assert controller["v_max"] == 60.0 and controller["b"] == 1120.0 and controller["zeta"] == 0.8
    assert simulator["load_torque"] == 0.24 and simulator["motor"]["k_t"] == 0.712
    argv = run_command(scenario, Path("p.yaml"), Path("bag"), Path("logs"))
    assert argv[argv.index("--setpoints") + 1] == f"--sequence 0 {4 * math.pi:.12g} --hold 0.5"
    assert argv[argv.index("--mode") + 1] == "lockstep"


def _result(campaign: str, index: int, settling: float) -> ScenarioResult:
    scenario = all_campaigns()[campaign].scenarios[index]
    move = Move(start=0.5, end=1.0, y0=0.0, target=1.0, settling_time=settling, overshoot=0.0,
                steady_state_error=0.0, peak_speed=1.0, speed_excess=0.0, saturation=0.0,
                limit=0.1, ratio=settling / 0.1)
    return ScenarioResult(scenario, Path("bag"), run=None, moves=(move,), wall_time=1.0)  # type: ignore[arg-type]


def test_checks_apply_the_issue_tolerances() -> None:
    # Table 2: +-3 ms absolute; first scenario is 2 pi, paper 0.131 s
    assert [c.passed for c in check("table2", [_result("table2", 0, 0.131 + 0.0029),
                                               _result("table2", 0, 0.131 - 0.0031)])] == [True, False]
    # Fig. 9: +-10 % relative; first scenario is pi, paper 0.106 s
    assert [c.passed for c in check("fig9", [_result("fig9", 0, 0.106 * 1.099),
                                             _result("fig9", 0, 0.106 * 0.899),
                                             _result("fig9", 0, math.nan)])] == [True, False, False]
    assert check("fig10", [_result("fig10", 0, 0.2)]) == []  # no published numbers


@pytest.mark.ros
def test_fig9_campaign_end_to_end(tmp_path: Path) -> None:
    """The Fig. 9 campaign over ROS: bags, figures, report, summary; analyze agrees."""
    out = tmp_path / "demo"
    result = subprocess.run([*PTOS, "demo", "--only", "fig9", "--out", str(out)],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Fig. 9" in result.stdout and result.stdout.count("PASS") == 3
    folder = out / "fig9"
    summary = json.loads((folder / "summary.json").read_text())
    assert [r["name"] for r in summary["runs"]] == ["fig9_1pi", "fig9_2pi", "fig9_4pi"]
    for run, (multiple, published) in zip(summary["runs"], paper.FIG9_SETTLING.items()):
        out_move, back_move = run["moves"]
        assert out_move["target"] == pytest.approx(multiple * math.pi)
        assert out_move["settling_time"] == pytest.approx(published, rel=0.10)
        assert out_move["overshoot"] <= 2.0 and back_move["target"] == pytest.approx(0.0)
        # the bag analysed again from the command line gives the same metrics
        again = cli_helpers.ptos("analyze", "--json", str(folder / run["bag"]))  # in process
        assert again.returncode == 0, again.stderr
        moves = [{k: v for k, v in m.items() if k != "bag"} for m in json.loads(again.stdout)["moves"]]
        assert moves == run["moves"]
    report = (folder / "report.md").read_text()
    assert "| π |" in report.replace("| π, ", "| π |") and "ASSUMED" in report
    assert (out / "report.md").read_text().count("PASS") == 3

    # the figures: written, non-blank, and their content as plotted
    from matplotlib.image import imread

    from ptos_servo.analysis.figures import dq_panel, four_panel
    from ptos_servo.analysis.run_data import RunData

    for name in summary["figures"]:
        pixels = imread(folder / name)
        assert pixels.shape[0] > 400 and pixels.shape[1] > 600 and float(np.std(pixels)) > 0.05
    runs = [RunData.from_bag(folder / r["bag"], label=r["label"]) for r in summary["runs"]]
    figure = four_panel(runs, summary["title"])
    assert len(figure.axes) == 4
    for axes in figure.axes:
        assert len([line for line in axes.get_lines() if line.get_label() in {"π", "2π", "4π"}]) == 3
        assert "[" in axes.get_ylabel()
    assert all("[s]" in axes.get_xlabel() for axes in figure.axes[-2:])  # the bottom row
    legend = figure.axes[0].get_legend() or figure.legends[0]
    assert [t.get_text() for t in legend.get_texts()][:3] == ["π", "2π", "4π"]
    assert dq_panel(runs) is not None  # motor state was recorded
