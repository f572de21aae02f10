"""The controller the product pairs with each plant (issue 11 item 7 on the PMSM): ``ptos run``
and ``ptos offline`` give the controller facing the PMSM the drive model
config/ptos_pmsm_drive.yaml by default (so every v_max is kept there), the double integrator
the paper's controller alone (Table 2 bit-identical); an explicit ``--config`` or
``--paper-controller`` gives the user's files / the paper's controller only."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import cli_helpers
import pytest

from ptos_servo.closedloop.experiments import default_controller
from ptos_servo.core.params import PtosParams
from ptos_servo.errors import ParameterError
from ptos_servo.paramfile import node_section
from ptos_servo.workspace import DEFAULT_CONFIGS, config_dir, default_configs

DRIVE_FILE = config_dir() / "ptos_pmsm_drive.yaml"
#: issue 11 item 7: peak true speed <= v_max + 2 % for every move
SPEED_TOLERANCE_PERCENT = 2.0


# --- one source of truth: the files, read by run (paths) and offline (parameters) ---------

def test_default_files_per_plant() -> None:
    paper = [config_dir() / name for name in DEFAULT_CONFIGS]
    assert default_configs() == paper
    assert default_configs("double_integrator") == paper
    assert default_configs("pmsm") == [*paper, DRIVE_FILE]


def test_the_controller_per_plant_is_the_files_values() -> None:
    assert default_controller("double_integrator") == PtosParams()  # the paper's (Table 2)
    assert default_controller("pmsm", paper=True) == PtosParams()
    drive = node_section(DRIVE_FILE, "controller")
    pmsm = default_controller("pmsm")
    assert pmsm == PtosParams().replace(**drive)
    # the drive model is on, nothing else of the paper's design changed
    assert pmsm.tau_i > 0 and pmsm.kappa_i > 0 and pmsm.encoder_resolution > 0
    assert set(drive) == {"tau_i", "kappa_i", "encoder_resolution"}
    with pytest.raises(ParameterError, match="plant"):
        default_controller("linear_motor")


def test_from_files_merges_controller_sections_in_order(tmp_path: Path) -> None:
    later = tmp_path / "later.yaml"
    later.write_text("/**/controller:\n  ros__parameters:\n    zeta: 0.7\n    tau_i: 0.001\n")
    params = PtosParams.from_files([*default_configs("pmsm"), later])
    assert params.zeta == 0.7 and params.tau_i == 0.001  # the later file wins
    assert params.kappa_i == node_section(DRIVE_FILE, "controller")["kappa_i"]
    assert PtosParams.from_files(default_configs()[1:]) == PtosParams()  # simulator file only
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller:\n  ros__parameters:\n    zeta_: 0.7\n")
    with pytest.raises(ParameterError, match="zeta"):
        PtosParams.from_files([bad])


# --- ptos run: the default plan -------------------------------------------------------------

def _controller_configs(*words: str) -> list[str]:
    from ptos_servo.cli import run

    parser = argparse.ArgumentParser()
    run.register(parser.add_subparsers())
    argv = dict(run.commands(parser.parse_args(["run", *words])))["controller"]
    return [argv[i + 1] for i, word in enumerate(argv) if word == "--config"]


def test_run_gives_the_pmsm_controller_the_drive_model() -> None:
    paper = [str(path) for path in default_configs()]
    assert _controller_configs() == [*paper, str(DRIVE_FILE)]  # default plant: pmsm
    assert _controller_configs("--plant", "pmsm", "--mode", "lockstep") == [*paper, str(DRIVE_FILE)]
    assert _controller_configs("--plant", "double_integrator") == paper
    assert _controller_configs("--plant", "double-integrator") == paper
    # an explicit --config: the user's files only
    mine = str(config_dir() / "ptos_paper.yaml")
    assert _controller_configs("--config", mine) == [mine]


# --- ptos offline step --plant pmsm: every v_max kept with the defaults -----------------------

def _step(*words: str) -> dict:
    result = cli_helpers.ptos("offline", "step", "--plant", "pmsm", "--json", *words)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


@pytest.mark.parametrize("v_max, target, duration", [
    (1.0, 1.5, 2.0),      # a cruise of about 1.3 s at 3.2 encoder counts a sample
    (5.0, 2 * math.pi, 2.0),
    (20.0, 4 * math.pi, 1.2),
    (60.0, 8 * math.pi, 0.8),
])
def test_offline_step_on_pmsm_keeps_v_max_by_default(v_max: float, target: float,
                                                     duration: float) -> None:
    metrics = _step("--target", repr(target), "--v-max", repr(v_max), "--duration", repr(duration))
    assert metrics["peak_speed"] >= 0.9 * v_max  # it cruised
    assert metrics["speed_excess_percent"] <= SPEED_TOLERANCE_PERCENT, metrics
    assert metrics["settling_time"] is not None and metrics["overshoot_percent"] <= 2.0, metrics


def test_paper_controller_option_gives_the_bare_paper_controller() -> None:
    """The paper's controller alone on the PMSM: the issue's +4.3 % at v_max = 5 (what the
    drive model removes), and the same move as ``single_move(PtosParams(), ...)``."""
    from ptos_servo.closedloop.experiments import PlantSetup, single_move

    words = ("--target", "6.283", "--v-max", "5", "--duration", "2")
    bare = _step(*words, "--paper-controller")
    assert bare == single_move(PtosParams(v_max=5.0), PlantSetup(kind="pmsm"), 6.283, 2.0).as_dict()
    assert bare["speed_excess_percent"] > SPEED_TOLERANCE_PERCENT
    assert _step(*words)["speed_excess_percent"] <= SPEED_TOLERANCE_PERCENT
