"""`ptos identify` on lockstep bags of the PMSM simulator (encoder noise on): b within +-3 %
of the motor's for b = 840, 1120, 1400 while the controller keeps b = 1120 (as Fig. 14).

The simulator's current loop runs with its dq decoupling feed-forward on: without it the
back-EMF ramp during an acceleration leaves the q current ~10 % below its command (the
integrator chases a ramp), so the gain from command to acceleration -- what a command-based
identification measures, and what the position loop sees -- is about 0.9 b (see the
report of the design branch)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

PTOS = [sys.executable, "-m", "ptos_servo.cli.main"]
CONFIG = Path(__file__).resolve().parent.parent / "config"


@pytest.mark.parametrize("b, load", [(840.0, 0.0), (1120.0, 0.1), (1400.0, 0.0)])
def test_identify_recovers_motor_b(tmp_path, b, load) -> None:
    config = tmp_path / "sim.yaml"
    config.write_text(
        "simulator:\n  ros__parameters:\n"
        f"    motor:\n      b: {b}\n"
        "    current_loop:\n      decoupling: true\n"
        "    encoder:\n      noise_std: 0.0003\n      seed: 3\n"
        f"    load_torque: {load}\n")
    bag = tmp_path / "bag"
    result = subprocess.run(
        [*PTOS, "run", "--mode", "lockstep", "--plant", "pmsm", "--record", str(bag),
         "--config", str(CONFIG / "ptos_paper.yaml"), "--config", str(CONFIG / "pmsm_60cb020c.yaml"),
         "--config", str(config), "--setpoints", "--square 6.283 --period 0.4 --cycles 2",
         "--log-dir", str(tmp_path / "logs")],
        capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout + result.stderr
    plot = tmp_path / "fit.png"
    out = subprocess.run([*PTOS, "identify", str(bag), "--json", "--plot", str(plot)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    fit = json.loads(out.stdout)
    assert fit["b"] == pytest.approx(b, rel=0.03)
    assert 0.0 < fit["ci"]["b"] < 0.03 * b
    assert fit["load"] == pytest.approx(load / 0.712, abs=0.03)  # T_L / k_t [A]
    assert abs(fit["coulomb"]) < 0.03 and abs(fit["viscous"]) < 1e-3
    assert plot.stat().st_size > 10_000
