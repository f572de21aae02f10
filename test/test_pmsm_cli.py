"""`ptos offline step --plant pmsm [--load-torque]` through the installed command."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PTOS = ROOT / ".venv" / "bin" / "ptos"


def ptos(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    if not PTOS.exists():
        pytest.skip(f"{PTOS} missing: run `make setup`")
    proc = subprocess.run([str(PTOS), *args], capture_output=True, text=True, timeout=120)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_step_on_pmsm_with_load_prints_json_metrics() -> None:
    target = str(2 * math.pi)
    pmsm = json.loads(ptos("offline", "step", "--target", target, "--plant", "pmsm",
                           "--load-torque", "0.24", "--json").stdout)
    assert pmsm["settling_time"] == pytest.approx(0.142, abs=0.01)
    assert pmsm["overshoot_percent"] <= 2.0
    assert pmsm["steady_state_error"] <= 2 * 2 * math.pi / 10000
    # the same load on the double integrator is d = -T_L/k_t: close, not identical
    di = json.loads(ptos("offline", "step", "--target", target, "--load-torque", "0.24",
                         "--json").stdout)
    assert di["settling_time"] == pytest.approx(pmsm["settling_time"], abs=0.01)
    assert di["settling_time"] != pmsm["settling_time"]


def test_step_on_pmsm_text_and_config_errors(tmp_path: Path) -> None:
    out = ptos("offline", "step", "--target", "3.14159", "--plant", "pmsm").stdout
    assert "settling_time" in out and "overshoot_percent" in out
    bad = tmp_path / "bad.yaml"
    bad.write_text("simulator:\n  ros__parameters:\n    motor: {R_s: -1.0}\n")
    proc = ptos("offline", "step", "--target", "3", "--plant", "pmsm", "--pmsm-config",
                str(bad), check=False)
    assert proc.returncode == 2 and "R_s" in proc.stderr and "Traceback" not in proc.stderr
