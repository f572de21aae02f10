"""`ptos offline table2|step` (double integrator and PMSM plants) through the installed command."""

import json
import math
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PTOS = ROOT / ".venv" / "bin" / "ptos"
KEYS = {"target", "paper_ptos", "paper_ptos_vm100", "ptos", "ptos_vm100", "toc", "limit", "limit_vm100"}


def _ptos(*args, check=True):
    if not PTOS.exists():
        pytest.skip(f"{PTOS} missing: run `make setup`")
    proc = subprocess.run([str(PTOS), *args], capture_output=True, text=True, timeout=120)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_table2_json():
    lines = _ptos("offline", "table2", "--json", "--compare-observers").stdout.splitlines()
    rows = [json.loads(line) for line in lines]
    assert [round(r["target"] / math.pi) for r in rows] == [1, 2, 4, 8, 16]
    for r in rows:
        assert KEYS <= set(r)
        assert r["ptos_other_observer"] > r["ptos"]
    assert rows[0]["paper_ptos"] is None and rows[0]["paper_ptos_vm100"] is None
    for r in rows[1:]:
        assert abs(r["ptos"] - r["paper_ptos"]) <= 0.003
        assert abs(r["ptos_vm100"] - r["paper_ptos_vm100"]) <= 0.003


def test_table2_text():
    out = _ptos("offline", "table2").stdout
    assert "16pi" in out and "0.3250" in out and "limit_vm100" in out


def test_step_json_with_options():
    out = _ptos(
        "offline", "step", "--target", "12.566", "--v-max", "100", "--disturbance", "0.2",
        "--b-plant", "1120", "--zeta", "0.8", "--y-l", "1.2", "--alpha", "0.95",
        "--omega-o", "110", "--observer", "zoh", "--duration", "0.8", "--json",
    ).stdout
    m = json.loads(out)
    assert m["target"] == 12.566 and m["speed_excess_percent"] <= 2.0
    assert 0.15 < m["settling_time"] < 0.2 and m["steady_state_error"] <= 1e-6


def test_controller_b_error_leaves_the_plant_nominal():
    # --b changes only the controller (Fig. 14): slower than nominal, settles, small overshoot
    nominal = json.loads(_ptos("offline", "step", "--target", "3.14159", "--json").stdout)
    low = json.loads(_ptos("offline", "step", "--target", "3.14159", "--b", "840", "--json").stdout)
    matched = json.loads(_ptos("offline", "step", "--target", "3.14159", "--b", "840",
                               "--b-plant", "840", "--json").stdout)
    assert nominal["settling_time"] < low["settling_time"] <= 2 * nominal["settling_time"]
    assert low["overshoot_percent"] <= 6.0
    assert matched["settling_time"] != low["settling_time"]


def test_step_text_and_errors():
    out = _ptos("offline", "step", "--target", "3.14159").stdout
    assert "settling_time" in out and "overshoot_percent" in out
    bad = _ptos("offline", "step", "--target", "3", "--alpha", "1.5", check=False)
    assert bad.returncode == 2 and "alpha" in bad.stderr and "Traceback" not in bad.stderr
    zero = _ptos("offline", "step", "--target", "0", check=False)
    assert zero.returncode == 2 and "target" in zero.stderr


# --- the PMSM plant (issue 4): --plant pmsm, --load-torque, --pmsm-config ---


def test_step_on_pmsm_with_load_prints_json_metrics() -> None:
    target = str(2 * math.pi)
    pmsm = json.loads(_ptos("offline", "step", "--target", target, "--plant", "pmsm",
                            "--load-torque", "0.24", "--json").stdout)
    assert pmsm["settling_time"] == pytest.approx(0.142, abs=0.01)
    assert pmsm["overshoot_percent"] <= 2.0
    assert pmsm["steady_state_error"] <= 2 * 2 * math.pi / 10000
    # the same load on the double integrator is d = -T_L/k_t: close, not identical
    di = json.loads(_ptos("offline", "step", "--target", target, "--load-torque", "0.24",
                          "--json").stdout)
    assert di["settling_time"] == pytest.approx(pmsm["settling_time"], abs=0.01)
    assert di["settling_time"] != pmsm["settling_time"]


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
        assert r["plant"] == "double-integrator"
        assert r["ratio_cascade_ptos"] == pytest.approx(r["cascade_settling_time"] / r["ptos_settling_time"])
    out = _ptos("offline", "compare", "--plant", "pmsm", "--cascade-alpha", "0.8").stdout
    assert "on the pmsm" in out and "casc/ptos" in out and len(out.splitlines()) == 10
