"""``ptos analyze`` end to end on bags written with the mcap_ros2 writer, and on peer bags."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import cli_helpers
import pytest

from analysis_bags import REPO_ROOT, controller_state, header, motor_state, write_bag
from ptos_servo.analysis.moves import analyze
from ptos_servo.analysis.run_data import BagTopics, RunData
from ptos_servo.errors import BagError, TopicNotFoundError

PEER_BAGS = REPO_ROOT.parent / "shared" / "peer-bags"
EPOCH_NS = 1_700_000_000_123_456_789  # header stamps like a live recording's [ns]
T = 0.002
TAU = 0.02
LEVELS = (math.pi, -math.pi, 2 * math.pi)
PERIOD = 0.3


def square_wave() -> dict[str, np.ndarray]:
    """A square-wave run: y follows each set-point step exactly with time constant TAU."""
    n = int(round(PERIOD / T))
    t = np.arange(n * len(LEVELS)) * T
    r, y = np.repeat(LEVELS, n), np.empty(n * len(LEVELS))
    y0 = 0.0
    for i, level in enumerate(LEVELS):
        tt = np.arange(n) * T
        y[i * n:(i + 1) * n] = level + (y0 - level) * np.exp(-tt / TAU)
        y0 = level + (y0 - level) * math.exp(-PERIOD / TAU)
    v = np.gradient(y, t)
    u = np.clip(v / 60.0, -1.5, 1.5)
    return {"t": t, "r": r, "y": y, "v": v, "u": u, "d_hat": 0.1 + 0.0 * t}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple[Path, dict[str, np.ndarray]]:
    """A bag as the project's recorder writes it: controller_state and motor_state."""
    run = square_wave()
    messages = []
    for k, t in enumerate(run["t"]):
        messages.append(("/controller_state", "ptos_msgs/msg/ControllerState", t,
                         controller_state(t, run["r"][k], run["y"][k], run["v"][k],
                                          run["d_hat"][k], run["u"][k], EPOCH_NS)))
        messages.append(("/motor_state", "ptos_msgs/msg/MotorState", t + T / 2,
                         motor_state(t + T / 2, run["y"][k], 1.01 * run["v"][k],
                                     run["u"][k], 24.0 * run["u"][k], EPOCH_NS)))
    bag = tmp_path_factory.mktemp("bags") / "square"
    write_bag(bag, messages, EPOCH_NS, log_delay=0.005)  # received 5 ms after the stamp
    return bag, run


def ptos(*args: str) -> subprocess.CompletedProcess[str]:
    return cli_helpers.ptos(*args, cwd=REPO_ROOT)


def test_from_bag_reads_header_stamps_and_motor_state(recorded) -> None:
    bag, run = recorded
    data = RunData.from_bag(bag)
    assert data.label == "square" and len(data) == run["t"].size
    np.testing.assert_allclose(data.t, run["t"], atol=2e-9)  # stamps, not log times
    np.testing.assert_allclose(data.y, run["y"])
    np.testing.assert_allclose(data.u, run["u"])
    assert data.motor is not None and data.motor.has_dq
    np.testing.assert_allclose(data.motor.t, run["t"] + T / 2, atol=2e-9)
    np.testing.assert_allclose(data.motor.uq, 24.0 * run["u"])


def test_cli_json_gives_the_metrics_of_the_run_that_made_the_bag(recorded, tmp_path) -> None:
    bag, run = recorded
    result = ptos("analyze", str(bag), "--json", "--plots", str(tmp_path / "plots"))
    assert result.returncode == 0, result.stderr
    moves = json.loads(result.stdout)["moves"]
    assert [m["target"] for m in moves] == pytest.approx(list(LEVELS))
    assert [m["start"] for m in moves] == pytest.approx([0.0, PERIOD, 2 * PERIOD], abs=1e-9)
    for m in moves:
        assert m["bag"] == str(bag)
        assert m["settling_time"] == pytest.approx(TAU * math.log(50.0), abs=1e-4)
        assert m["ratio"] == pytest.approx(m["settling_time"] / m["limit"])
    # the same run analysed in memory (true speed: the motor state's 1.01 v)
    from types import SimpleNamespace

    trace = SimpleNamespace(t=run["t"], r=run["r"], y_meas=run["y"], v=1.01 * run["v"],
                            v_hat=run["v"], d_hat=run["d_hat"], u=run["u"], mode=run["t"] * 0)
    direct = [m.as_dict() for m in analyze(RunData.from_trace(trace))]
    for got, want in zip(moves, direct):
        for key in ("settling_time", "overshoot", "steady_state_error", "saturation", "limit"):
            assert got[key] == pytest.approx(want[key], rel=1e-9, abs=1e-12), key
        assert got["peak_speed"] == pytest.approx(want["peak_speed"], rel=0.05)
    assert {p.name for p in (tmp_path / "plots").iterdir()} == {"moves.png", "moves_dq.png"}
    assert all(p.stat().st_size > 20_000 for p in (tmp_path / "plots").iterdir())


def test_cli_table_lists_each_move(recorded) -> None:
    bag, _ = recorded
    result = ptos("analyze", str(bag), "--v-max", "100")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert "settle[s]" in lines[0] and "ratio" in lines[0]
    assert len(lines) == 1 + len(LEVELS)
    assert lines[1].split()[4] == f"{LEVELS[0]:.4f}"  # bag, #, start, y0, target


def test_lockstep_bag_stamped_from_zero_keeps_its_first_sample_first(tmp_path) -> None:
    """A lockstep run is stamped on simulated time from exactly 0: stamp 0 is a stamp."""
    run = square_wave()
    messages = [("/controller_state", "ptos_msgs/msg/ControllerState", t,
                 controller_state(t, run["r"][k], run["y"][k], run["v"][k], run["d_hat"][k],
                                  run["u"][k], 0)) for k, t in enumerate(run["t"])]
    bag = tmp_path / "lockstep"
    write_bag(bag, messages, EPOCH_NS)  # logged on the wall clock, stamped from 0
    data = RunData.from_bag(bag)
    np.testing.assert_allclose(data.t, run["t"], atol=1e-9)
    np.testing.assert_allclose(data.y, run["y"])
    assert len(analyze(data)) == len(LEVELS)


def test_bag_of_another_tool_with_encoder_and_setpoint_topics(tmp_path) -> None:
    """sensor_msgs/JointState 'encoder' (header stamps) + std_msgs/Float64 'setpoint'
    (no header: log time), with no controller_state topic."""
    t = np.arange(0.0, 0.5, 0.001)
    target = 4 * math.pi
    y = target * (1.0 - np.exp(-np.maximum(t - 0.1, 0.0) / TAU))
    messages = [("/setpoint", "std_msgs/msg/Float64", 0.0, {"data": 0.0}),
                ("/setpoint", "std_msgs/msg/Float64", 0.1, {"data": target})]
    messages += [("/encoder", "sensor_msgs/msg/JointState", tk,
                  {"header": header(tk), "name": ["axis"], "position": [yk], "velocity": [],
                   "effort": []}) for tk, yk in zip(t, y)]
    bag = tmp_path / "other"
    write_bag(bag, sorted(messages, key=lambda m: m[2]))
    topics = BagTopics(encoder="encoder", setpoint="setpoint")
    data = RunData.from_bag(bag, topics)
    assert np.isnan(data.d_hat).all() and np.isnan(data.r).sum() == 0
    result = ptos("analyze", str(bag), "--json", "--topic-encoder", "encoder",
                  "--topic-setpoint", "setpoint")
    assert result.returncode == 0, result.stderr
    (move,) = json.loads(result.stdout)["moves"]
    assert move["target"] == pytest.approx(target) and move["start"] == pytest.approx(0.1)
    assert move["settling_time"] == pytest.approx(TAU * math.log(50.0), abs=1e-4)
    # v_hat is the central difference; its largest value is the one just after the step:
    # (y(0.1 + 2 dt) − y(0.1)) / (2 dt) = target (1 − exp(−2 dt / τ)) / (2 dt)
    dt = 0.001
    assert move["peak_speed"] == pytest.approx(target * -math.expm1(-2 * dt / TAU) / (2 * dt),
                                               rel=1e-6)
    with pytest.raises(TopicNotFoundError, match="encoder"):
        RunData.from_bag(bag, BagTopics(encoder="joints", setpoint="setpoint"))
    with pytest.raises(BagError, match="position\\[3\\]"):
        RunData.from_bag(bag, BagTopics(encoder="encoder", encoder_field="position[3]",
                                        setpoint="setpoint"))


@pytest.mark.skipif(not (PEER_BAGS / "talker").is_dir(), reason=f"no peer bags at {PEER_BAGS}")
def test_peer_bag_holds_no_moves() -> None:
    result = ptos("analyze", str(PEER_BAGS / "talker"), "--json")
    assert result.returncode == 0
    assert json.loads(result.stdout) == {"moves": []}
    (message,) = result.stderr.strip().splitlines()
    assert "holds no moves" in message and "controller_state" in message and "/topic" in message
    with pytest.raises(BagError, match="must be numbers"):  # std_msgs/String as a position
        RunData.from_bag(PEER_BAGS / "talker", BagTopics(controller=None, encoder="topic",
                                                         encoder_field="data", setpoint="topic"))


def test_bad_path_is_a_one_line_error(tmp_path) -> None:
    result = ptos("analyze", str(tmp_path / "missing"))
    assert result.returncode == 2
    assert result.stdout == ""
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("ptos: error:") and "missing" in line
    not_mcap = tmp_path / "junk.mcap"
    not_mcap.write_bytes(b"not an mcap file")
    with pytest.raises(BagError, match="junk.mcap"):
        RunData.from_bag(not_mcap)


def test_analysis_imports_without_rclpy() -> None:
    code = ("import sys, ptos_servo.analysis.run_data, ptos_servo.analysis.moves, "
            "ptos_servo.analysis.figures, ptos_servo.cli.analyze; "
            "assert 'rclpy' not in sys.modules, 'rclpy loaded'")
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO_ROOT, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr


def test_bag_whose_set_point_never_changes_holds_no_moves(tmp_path) -> None:
    messages = [("/controller_state", "ptos_msgs/msg/ControllerState", k * T,
                 controller_state(k * T, 1.0, 1.0, 0.0, 0.0, 0.0)) for k in range(50)]
    bag = tmp_path / "held"
    write_bag(bag, messages)
    assert analyze(RunData.from_bag(bag)) == []
    result = ptos("analyze", str(bag), "--plots", str(tmp_path / "plots"))
    assert result.returncode == 0 and result.stdout == ""
    assert "holds no moves (the set-point never changes)" in result.stderr
    assert not (tmp_path / "plots").exists()
