"""`ptos identify` on the PMSM simulator's closed loop (encoder noise on): b within +-3 % of
the motor's for b = 840, 1120, 1400 while the controller keeps b = 1120 (as Fig. 14).

The identification's accuracy is judged on the offline closed loop (the same plant, law and
samples as a lockstep run: ``test_nodes_lockstep`` holds them equal to 1e-9); once, end to
end, on the bag of a recorded ``ptos run --mode lockstep`` through ``ptos identify``.

The simulator's current loop runs with its dq decoupling feed-forward on: without it the
back-EMF ramp during an acceleration leaves the q current ~10 % below its command (the
integrator chases a ramp), so the gain from command to acceleration -- what a command-based
identification measures, and what the position loop sees -- is about 0.9 b."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cli_helpers
import pytest

PTOS = [sys.executable, "-m", "ptos_servo.cli.main"]
CONFIG = Path(__file__).resolve().parent.parent / "config"
#: the set-points of every run: ``--square 6.283 --period 0.4 --cycles 2``
SQUARE = (6.283, 0.4, 2)
NOISE_STD, SEED = 0.0003, 3


def check_fit(fit: dict, b: float, load: float) -> None:
    assert fit["b"] == pytest.approx(b, rel=0.03)
    assert 0.0 < fit["ci"]["b"] < 0.03 * b
    assert fit["load"] == pytest.approx(load / 0.712, abs=0.03)  # T_L / k_t [A]
    assert abs(fit["coulomb"]) < 0.03 and abs(fit["viscous"]) < 1e-3


@pytest.mark.parametrize("b, load", [(840.0, 0.0), (1120.0, 0.1), (1400.0, 0.0)])
def test_identify_recovers_motor_b_of_the_closed_loop(b, load) -> None:
    from ptos_servo.analysis.identify import identify
    from ptos_servo.closedloop.simulate import simulate
    from ptos_servo.core.params import PtosParams
    from ptos_servo.paramfile import node_section
    from ptos_servo.setpoints import square
    from ptos_sim.params import PmsmConfig
    from ptos_sim.stepping import SimulatorSettings, make_plant

    values = node_section(CONFIG / "pmsm_60cb020c.yaml", "simulator")
    values = {**values, "load_torque": load,
              "motor": {**(values.get("motor") or {}), "b": b},
              "current_loop": {**(values.get("current_loop") or {}), "decoupling": True},
              "encoder": {**(values.get("encoder") or {}), "noise_std": NOISE_STD, "seed": SEED}}
    plant, _ = make_plant(SimulatorSettings(plant="pmsm"), PmsmConfig.from_mapping(values))
    plant.reset()
    params = PtosParams.from_yaml(CONFIG / "ptos_paper.yaml")
    schedule = square(*SQUARE)

    def setpoint(t: float) -> float:
        return next((r for at, r in reversed(schedule.events) if at <= t + 1e-9), 0.0)

    trace = simulate(params, plant, setpoint, schedule.end)
    check_fit(identify(trace.y_meas, trace.u, params.T).as_dict(), b, load)


@pytest.mark.ros
def test_identify_of_a_recorded_lockstep_run(tmp_path) -> None:
    b, load = 1120.0, 0.1
    config = tmp_path / "sim.yaml"
    config.write_text(
        "simulator:\n  ros__parameters:\n"
        f"    motor:\n      b: {b}\n"
        "    current_loop:\n      decoupling: true\n"
        f"    encoder:\n      noise_std: {NOISE_STD}\n      seed: {SEED}\n"
        f"    load_torque: {load}\n")
    bag = tmp_path / "bag"
    amplitude, period, cycles = SQUARE
    result = subprocess.run(
        [*PTOS, "run", "--mode", "lockstep", "--plant", "pmsm", "--record", str(bag),
         "--config", str(CONFIG / "ptos_paper.yaml"), "--config", str(CONFIG / "pmsm_60cb020c.yaml"),
         "--config", str(config), "--setpoints", f"--square {amplitude} --period {period} --cycles {cycles}",
         "--log-dir", str(tmp_path / "logs")],
        capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout + result.stderr
    plot = tmp_path / "fit.png"
    out = cli_helpers.ptos("identify", str(bag), "--json", "--plot", str(plot))  # in process
    assert out.returncode == 0, out.stderr
    check_fit(json.loads(out.stdout), b, load)
    assert plot.stat().st_size > 10_000
