"""`ptos offline table2|step|compare` through its command line (in process): options parsed into the
experiments' dataclasses, results printed (the experiments' values: test_core_experiments.py,
test_core_table2.py, test_core_baseline.py)."""

import json
import math
from dataclasses import replace
from pathlib import Path

import cli_helpers
import pytest

from ptos_servo.closedloop.experiments import PlantSetup, single_move
from ptos_servo.core.params import PtosParams
from ptos_servo.paramfile import node_section
from ptos_sim.params import PmsmConfig

ROOT = Path(__file__).resolve().parent.parent
KEYS = {"target", "paper_ptos", "paper_ptos_vm100", "ptos", "ptos_vm100", "toc", "limit", "limit_vm100",
        "ratio_ptos_limit", "ratio_ptos_vm100_limit"}


def _ptos(*args, check=True):
    proc = cli_helpers.ptos(*args)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_table2_json():
    lines = _ptos("offline", "table2", "--json", "--compare-observers").stdout.splitlines()
    rows = [json.loads(line) for line in lines]
    assert [round(r["target"] / math.pi) for r in rows] == [1, 2, 4, 8, 16]
    for r in rows:
        assert set(r) == KEYS | {"observer", "ptos_other_observer", "ptos_vm100_other_observer"}
        assert r["observer"] == "zoh"
    assert rows[0]["paper_ptos"] is None and rows[0]["paper_ptos_vm100"] is None
    plain = json.loads(_ptos("offline", "table2", "--json", "--observer", "paper").stdout.splitlines()[1])
    assert set(plain) == KEYS | {"observer"} and plain["observer"] == "paper"
    assert plain["ptos"] == rows[1]["ptos_other_observer"]


def test_table2_text():
    out = _ptos("offline", "table2").stdout
    assert "16pi" in out and "0.3250" in out and "limit_vm100" in out


def test_step_json_with_options_is_the_library_move():
    out = _ptos(
        "offline", "step", "--target", "12.566", "--v-max", "100", "--disturbance", "0.2",
        "--b-plant", "1120", "--zeta", "0.8", "--y-l", "1.2", "--alpha", "0.95",
        "--omega-o", "110", "--observer", "zoh", "--duration", "0.8", "--json",
    ).stdout
    params = PtosParams(v_max=100.0, zeta=0.8, y_l=1.2, alpha=0.95, omega_o=110.0, observer="zoh")
    assert json.loads(out) == single_move(params, PlantSetup(disturbance=0.2), 12.566, 0.8).as_dict()


def test_controller_b_and_plant_b_options():
    # --b is the controller's, --b-plant the plant's
    low = json.loads(_ptos("offline", "step", "--target", "3.14159", "--b", "840", "--json").stdout)
    matched = json.loads(_ptos("offline", "step", "--target", "3.14159", "--b", "840",
                               "--b-plant", "840", "--json").stdout)
    config = replace(PmsmConfig(), motor=replace(PmsmConfig().motor, b=840.0))
    assert low == single_move(PtosParams(b=840.0), PlantSetup(), 3.14159).as_dict()
    assert matched == single_move(PtosParams(b=840.0), PlantSetup(config=config), 3.14159).as_dict()


def test_step_text_and_errors():
    out = _ptos("offline", "step", "--target", "3.14159").stdout
    assert "settling_time" in out and "overshoot_percent" in out
    bad = _ptos("offline", "step", "--target", "3", "--alpha", "1.5", check=False)
    assert bad.returncode == 2 and "alpha" in bad.stderr and "Traceback" not in bad.stderr
    zero = _ptos("offline", "step", "--target", "0", check=False)
    assert zero.returncode == 2 and "target" in zero.stderr and "Traceback" not in zero.stderr
    plant = _ptos("offline", "step", "--target", "3", "--plant", "stepper", check=False)
    assert plant.returncode == 2 and "double_integrator" in plant.stderr


# --- the PMSM plant (issue 4): --plant pmsm, --load-torque, --pmsm-config ---


def test_step_on_pmsm_with_load_prints_json_metrics() -> None:
    target = 2 * math.pi
    pmsm = json.loads(_ptos("offline", "step", "--target", repr(target), "--plant", "pmsm",
                            "--load-torque", "0.24", "--json").stdout)
    # the controller facing the PMSM: the paper's with the drive model (ptos_pmsm_drive.yaml)
    drive = PtosParams().replace(**node_section(ROOT / "config" / "ptos_pmsm_drive.yaml",
                                                "controller"))
    expected = single_move(drive, PlantSetup(kind="pmsm", load_torque=0.24), target)
    assert pmsm == expected.as_dict()
    bare = json.loads(_ptos("offline", "step", "--target", repr(target), "--plant", "pmsm",
                            "--load-torque", "0.24", "--json", "--paper-controller").stdout)
    assert bare == single_move(PtosParams(), PlantSetup(kind="pmsm", load_torque=0.24),
                               target).as_dict()


def test_step_on_pmsm_text_and_config_errors(tmp_path: Path) -> None:
    out = _ptos("offline", "step", "--target", "3.14159", "--plant", "pmsm").stdout
    assert "settling_time" in out and "overshoot_percent" in out
    bad = tmp_path / "bad.yaml"
    bad.write_text("simulator:\n  ros__parameters:\n    motor: {R_s: -1.0}\n")
    proc = _ptos("offline", "step", "--target", "3", "--plant", "pmsm", "--pmsm-config",
                 str(bad), check=False)
    assert proc.returncode == 2 and "R_s" in proc.stderr and "Traceback" not in proc.stderr


def test_compare_json_and_text():
    rows = [json.loads(line) for line in _ptos("offline", "compare", "--json").stdout.splitlines()]
    assert [round(r["target"] / math.pi) for r in rows] == [1, 2, 4, 8] * 2
    assert [r["load_torque"] for r in rows] == [0.0] * 4 + [pytest.approx(0.2 * 0.712)] * 4
    for r in rows:
        assert r["plant"] == "double_integrator"
        assert r["ratio_cascade_ptos"] == pytest.approx(r["cascade_settling_time"] / r["ptos_settling_time"])
    out = _ptos("offline", "compare", "--plant", "pmsm", "--cascade-alpha", "0.8").stdout
    assert "on the pmsm" in out and "casc/ptos" in out and len(out.splitlines()) == 10


def test_plant_spelling_with_hyphen_is_accepted_and_canonical():
    rows = [json.loads(line) for line in
            _ptos("offline", "compare", "--plant", "double-integrator", "--json").stdout.splitlines()]
    assert {r["plant"] for r in rows} == {"double_integrator"}
