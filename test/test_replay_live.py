"""Replay a recorded run's set-points into a fresh live loop (``ptos run --replay-setpoints``)
and compare the new run with the recorded one through the analysis."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from ptos_servo.analysis.moves import analyze
from ptos_servo.analysis.run_data import RunData
from ptos_servo.bag.decode import MessageDecoder
from ptos_servo.bag.reader import BagReader
from ptos_servo.cli import run as run_cli
from ptos_servo.errors import UserError
from ptos_servo.processes import ptos_argv
from ros_probe import loop_timing

SEQUENCE = "--sequence 0 3.1416 0 --hold 0.4"
HOLD = 0.4  # [s]
#: What is compared: the replayed run gets the same set-points (values, order, spacing) and
#: makes the same moves, each settling within its hold when both loops kept their timing
#: (:func:`ros_probe.loop_timing`, from the bags; a loop starved of CPU under stress
#: answered 929 of 2600 samples, p99 command latency 40-200 ms, overshoot 26-1168 %).
#: Settling times themselves are not compared: both runs are realtime, the simulator integrates over wall-clock intervals with
#: the command held, and a scheduler stall on a loaded 2-core machine is an extra loop delay
#: (seen: one recorded pi move at 0.249 s with 8 % overshoot against ~0.107 s normally).
#: Bit-identical reproduction is lockstep's job (test_cli_run: identical bags).
#: Set-point spacing in the replayed run against the recorded one [s]: each side's receive
#: time carries a scheduling delay of up to ~10 ms under load, and the first message on a
#: freshly matched topic was seen arriving 22 ms late (spacing 0.379 s for 0.401 s).
SPACING_TOL = 0.050
#: Safety limits for both runs: the default 20 ms encoder / command timeouts and the 1 rad
#: following-error window can trip on a loaded machine's stalls, and the latched FAULT would
#: make the runs differ for reasons that are not the replay's (the same slack as the other
#: realtime tests, ros_probe.SLACK). 0.5 s still catches a dead node.
TIMEOUTS_YAML = """\
controller:
  ros__parameters:
    encoder_timeout: 0.5
    following_error_window: .inf
simulator:
  ros__parameters:
    command_timeout: 0.5
"""


def _args(*words: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    run_cli.register(parser.add_subparsers())
    return parser.parse_args(["run", *words])


def _setpoint_bag(path: Path, times_s: list[float], values: list[float]) -> None:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from ptos_servo.bag.writer import BagWriter

    t0 = 5 * 10**9
    with BagWriter(path) as writer:
        writer.add_topic("/encoder", "std_msgs/msg/Float64")
        writer.add_topic("/setpoint", "std_msgs/msg/Float64")
        writer.write("/encoder", serialize_message(Float64(data=0.0)), t0)
        for t, r in zip(times_s, values):
            writer.write("/setpoint", serialize_message(Float64(data=r)), t0 + round(t * 1e9))
        writer.write("/encoder", serialize_message(Float64(data=0.0)), t0 + 3 * 10**9)


def test_replay_plan_and_user_errors(tmp_path: Path) -> None:
    """The plan: replay started last, from the first set-point (to the ms below), gated on the
    controller (answering samples), the simulator and the recorder; user errors before
    anything starts."""
    bag = tmp_path / "recorded"
    _setpoint_bag(bag, [1.2345678, 1.6345678], [0.0, 3.0])
    plan = dict(run_cli.commands(_args("--replay-setpoints", str(bag), "--record",
                                       str(tmp_path / "new"))))
    assert list(plan) == ["recorder", "controller", "simulator", "replay"]
    replay = plan["replay"]
    assert replay[:4] == ["replay", str(bag), "--topics", "/setpoint"]
    offset = float(replay[replay.index("--start-offset") + 1])
    assert offset == pytest.approx(1.234, abs=1e-12)  # never past the first set-point
    # the recorder subscribes a topic once it sees its publisher: every one of the loop's too
    recorder = ["encoder=2", "iq_command=2", "controller_state=1", "motor_state=1"]
    assert replay[replay.index("--wait-subscribers") + 1:] == ["setpoint=2", "load_torque=1",
                                                               *recorder]
    assert "--to-end" in replay and "load_torque" not in plan["recorder"]
    assert "--wait-controller" in replay  # and once the loop answers encoder samples

    with_load = dict(run_cli.commands(_args("--replay-setpoints", str(bag), "--replay-topics",
                                            "setpoint", "load_torque",
                                            "--record", str(tmp_path / "new2"))))
    assert with_load["recorder"][-1] == "load_torque"
    assert with_load["replay"][-6:] == ["setpoint=2", "load_torque=2", *recorder]
    with pytest.raises(UserError, match="no messages on /load_torque"):
        run_cli.commands(_args("--replay-setpoints", str(bag), "--replay-topics", "load_torque"))
    with pytest.raises(UserError, match="realtime only"):
        run_cli.commands(_args("--replay-setpoints", str(bag), "--mode", "lockstep"))


def _setpoints(bag: Path) -> tuple[list[float], np.ndarray]:
    reader = BagReader(bag)
    decode = MessageDecoder(reader)
    messages = list(reader.messages(topics=["/setpoint"]))
    return [decode(m).data for m in messages], np.array([m.log_time for m in messages]) * 1e-9


def _timing(bag: Path) -> tuple[bool, str]:
    """:func:`ros_probe.loop_timing` of a recorded realtime run: the encoder samples' stamps,
    and each command's publication time (the recorded source timestamp) after its sample."""
    reader = BagReader(bag)
    decode = MessageDecoder(reader)
    samples, delays = [], []
    for m in reader.messages(topics=["/encoder", "/iq_command"]):
        stamp = decode(m).header.stamp
        t = stamp.sec + stamp.nanosec * 1e-9
        if m.topic == "/encoder":
            samples.append(t)
        else:
            delays.append(m.publish_time * 1e-9 - t)
    return loop_timing(sorted(samples), delays)


def _run(processes, name: str, *words: str) -> None:
    child = processes.start(name, ptos_argv("run", "--plant", "double_integrator", *words))
    status = child.popen.wait(timeout=60)
    assert status == 0, child.log_path.read_text()


@pytest.mark.realtime
@pytest.mark.ros
@pytest.mark.timeout(120)
def test_replayed_setpoints_reproduce_the_recorded_run(tmp_path: Path, processes) -> None:
    timeouts = tmp_path / "timeouts.yaml"
    timeouts.write_text(TIMEOUTS_YAML)
    configs = [w for path in (*run_cli.default_configs(), timeouts) for w in ("--config", str(path))]
    recorded, replayed = tmp_path / "A", tmp_path / "B"
    _run(processes, "run_A", "--mode", "realtime", *configs, "--setpoints", SEQUENCE,
         "--record", str(recorded), "--log-dir", str(tmp_path / "logs_A"))
    _run(processes, "run_B", *configs, "--replay-setpoints", str(recorded),
         "--record", str(replayed), "--log-dir", str(tmp_path / "logs_B"))

    values_a, times_a = _setpoints(recorded)
    values_b, times_b = _setpoints(replayed)
    assert values_a == values_b == [0.0, 3.1416, 0.0]  # every set-point, once, in order
    # spacing from the first move on: the leading 0.0 (no move: the axis is at 0) is the
    # first message on a freshly matched topic and may reach a reader whose side of the
    # match completes later with the next one (reliable delivery, late: 7 us apart seen)
    np.testing.assert_allclose(np.diff(times_b[1:]), np.diff(times_a[1:]), atol=SPACING_TOL)

    moves_a = analyze(RunData.from_bag(recorded))
    moves_b = analyze(RunData.from_bag(replayed))
    assert [m.target for m in moves_a] == [m.target for m in moves_b] == [3.1416, 0.0]
    timing = {name: _timing(bag) for name, bag in (("A", recorded), ("B", replayed))}
    print(f"recorded run: {timing['A'][1]}; replayed run: {timing['B'][1]}")
    if timing["A"][0] and timing["B"][0]:  # both loops kept their timing: the loop's figures
        for a, b in zip(moves_a, moves_b):
            assert 0.0 < a.settling_time < HOLD and 0.0 < b.settling_time < HOLD, (a, b, timing)
    # the replay lasts as long as the recorded run: the last move keeps its whole hold
    assert moves_b[-1].end - moves_b[-1].start >= HOLD
