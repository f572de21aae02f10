"""Multi-axis runs (issue 12.5): ``ptos run --axes N`` plans N namespaced loops, each with its
own controller, simulator, set-point driver and (lockstep) its own ``<ns>/clock``; a recorded
two-axis lockstep run is analysed per axis, each axis moving to its own target as the
offline core does."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import cli_helpers
import pytest

from ptos_servo.analysis.axes import axis_topics, bag_axes, normalise_axis, select_axes
from ptos_servo.analysis.run_data import BagTopics
from ptos_servo.errors import TopicNotFoundError, UserError

PTOS = [sys.executable, "-m", "ptos_servo.cli.main"]


def _plan(*words: str) -> list[tuple[str, list[str]]]:
    from ptos_servo.cli import run
    from ptos_servo.cli.main import build_parser

    return run.commands(build_parser().parse_args(["run", *words]))


def _after_ros_args(argv: list[str]) -> list[str]:
    return argv[argv.index("--ros-args") + 1:]


def test_two_lockstep_axes_are_two_loops_on_their_own_clocks(tmp_path) -> None:
    plan = dict(_plan("--axes", "2", "--mode", "lockstep", "--record", str(tmp_path / "bag"),
                      "--setpoints", "--sequence 0 1 --hold 0.2",
                      "--setpoints", "--sequence 0 -2 --hold 0.3"))
    assert list(plan) == ["recorder"] + [f"axis{k}.{role}" for k in (1, 2)
                                         for role in ("controller", "setpoint", "simulator")]
    for k in (1, 2):
        for role in ("controller", "setpoint", "simulator"):
            ros = _after_ros_args(plan[f"axis{k}.{role}"])
            assert ["-r", f"__ns:=/axis{k}", "-r", f"/clock:=/axis{k}/clock"] == ros[-4:], role
    # each axis its own schedule: its words, its stop time
    assert plan["axis1.setpoint"][1:6] == ["--sequence", "0", "1", "--hold", "0.2"]
    assert "stop_time:=0.4" in plan["axis1.simulator"]
    assert "stop_time:=0.6" in plan["axis2.simulator"]
    assert "lockstep_recorders:=1" in plan["axis2.simulator"]
    recorder = plan["recorder"]
    recorded = recorder[recorder.index("--topics") + 1:recorder.index("--expect")]
    assert "/axis1/controller_state" in recorded and "/axis2/motor_state" in recorded
    assert len(recorded) == 10
    # the run ends once the bag holds each axis's samples: 0.4 s and 0.6 s at T = 2 ms,
    # a MotorState every 5th, the schedule's set-points
    expected = recorder[recorder.index("--expect") + 1:]
    assert {"/axis1/encoder=200", "/axis1/controller_state=200", "/axis1/motor_state=40",
            "/axis1/setpoint=2", "/axis2/iq_command=300", "/axis2/setpoint=2"} <= set(expected)
    assert len(expected) == 10


def test_realtime_axes_share_the_wall_clock_and_one_schedule() -> None:
    plan = dict(_plan("--axes", "3", "--setpoints", "1.0"))
    assert [n for n in plan if n.endswith(".setpoint")] == [f"axis{k}.setpoint" for k in (1, 2, 3)]
    for name, argv in plan.items():
        assert not any(w.startswith("/clock:=") for w in argv), name
        assert f"__ns:=/{name.split('.')[0]}" in argv


def test_single_axis_plan_is_unchanged() -> None:
    names = [n for n, _ in _plan("--mode", "lockstep", "--setpoints", "1.0")]
    assert names == ["controller", "setpoint", "simulator"]
    assert not any("__ns" in w for _, argv in _plan() for w in argv)


@pytest.mark.parametrize("words", [
    ["--axes", "0"],
    ["--axes", "2", "--setpoints", "1", "--setpoints", "2", "--setpoints", "3"],
    ["--setpoints", "1", "--setpoints", "2"],
    ["--axes", "2", "--replay-setpoints", "somewhere"],
])
def test_axis_user_errors(words) -> None:
    with pytest.raises(UserError):
        _plan(*words)


def test_bag_axes_and_their_topics() -> None:
    topics = ["/axis10/controller_state", "/axis2/controller_state", "/axis2/motor_state",
              "/axis1/controller_state", "/diagnostics"]
    assert bag_axes(topics, "controller_state") == ["/axis1", "/axis2", "/axis10"]
    assert bag_axes(["/controller_state", "/motor_state"], "controller_state") == [""]
    assert bag_axes(topics, "/joint_states") == [""]  # an absolute topic: as given
    assert bag_axes(topics, None) == [""]
    assert normalise_axis("axis2/") == normalise_axis("/axis2") == "/axis2"
    assert select_axes(["/axis1", "/axis2"], ["axis2"], "bag") == ["/axis2"]
    with pytest.raises(TopicNotFoundError, match="no axis /axis3; the bag's axes: /axis1, /axis2"):
        select_axes(["/axis1", "/axis2"], ["/axis3"], "bag")
    chosen = axis_topics(BagTopics(encoder="/joint_states"), "/axis2")
    assert (chosen.controller, chosen.motor, chosen.encoder, chosen.setpoint) == (
        "/axis2/controller_state", "/axis2/motor_state", "/joint_states", None)
    assert axis_topics(BagTopics(), "") == BagTopics()


TARGETS = {"/axis1": 3.1416, "/axis2": -1.5708}
HOLD = 0.4


@pytest.mark.ros
def test_recorded_two_axis_lockstep_run_analysed_per_axis(tmp_path) -> None:
    """Each axis of a recorded two-axis lockstep run (double integrator) moves to its own
    target at its own set-point instant; analysed per axis, its move equals the offline
    core's single move within one sample; ``--axis`` selects one axis."""
    from ptos_servo.closedloop.experiments import PlantSetup, single_move
    from ptos_servo.core.params import PtosParams

    bag = tmp_path / "bag"
    result = subprocess.run(
        [*PTOS, "run", "--axes", "2", "--mode", "lockstep", "--plant", "double_integrator",
         "--record", str(bag), "--log-dir", str(tmp_path / "logs"),
         *(w for target in TARGETS.values()
           for w in ("--setpoints", f"--sequence 0 {target} --hold {HOLD}"))],
        capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout + result.stderr
    for k in (1, 2):
        log = (tmp_path / "logs" / f"axis{k}.simulator.log").read_text()
        assert "lockstep: controller found" in log, log
    analysed = cli_helpers.ptos("analyze", str(bag), "--json")  # in process
    assert analysed.returncode == 0, analysed.stderr
    moves = json.loads(analysed.stdout)["moves"]
    assert [(m["axis"], m["target"]) for m in moves] == list(TARGETS.items())
    for move in moves:
        offline = single_move(PtosParams(), PlantSetup(), move["target"])
        assert move["start"] == pytest.approx(HOLD, abs=1e-6)  # its own simulated time
        assert move["settling_time"] == pytest.approx(offline.settling_time, abs=0.0021)
        assert move["overshoot"] == pytest.approx(offline.overshoot_percent, abs=0.2)
    one = cli_helpers.ptos("analyze", str(bag), "--json", "--axis", "axis2")
    assert one.returncode == 0, one.stderr
    assert json.loads(one.stdout)["moves"] == moves[1:]
    table = cli_helpers.ptos("analyze", str(bag))
    assert table.stdout.splitlines()[0].startswith("bag axis")
    assert sum(f"{bag} /axis{k}" in table.stdout for k in (1, 2)) == 2
    missing = cli_helpers.ptos("analyze", str(bag), "--axis", "/axis3")
    assert missing.returncode == 2 and "no axis /axis3" in missing.stderr


class FakeChild:
    def __init__(self, name: str, returncode: int | None = None) -> None:
        self.name = name
        self.popen = type("Popen", (), {"returncode": returncode})()

    @property
    def running(self) -> bool:
        return self.popen.returncode is None


class FakeGroup:
    def __init__(self, children: list[FakeChild]) -> None:
        self.children = children


def test_a_multi_axis_run_ends_when_every_driver_has_finished(capsys) -> None:
    from ptos_servo.cli.run import wait_for_end

    names = [f"axis{k}.{role}" for k in (1, 2) for role in ("controller", "setpoint", "simulator")]
    children = {n: FakeChild(n) for n in names}
    group = FakeGroup(list(children.values()))
    children["axis1.setpoint"].popen.returncode = 0  # one axis done: the run goes on
    begin = time.monotonic()
    assert wait_for_end(group, children, duration=0.3) == 0
    assert time.monotonic() - begin >= 0.3  # ended by the duration, not by one driver
    children["axis2.setpoint"].popen.returncode = 0
    assert wait_for_end(group, children, duration=30.0) == 0  # every driver: the end
    children["axis2.simulator"].popen.returncode = 1  # a node exiting ends it with 1
    assert wait_for_end(group, children, duration=30.0) == 1
    assert capsys.readouterr().out.strip() == "ptos run: axis2.simulator exited with status 1"


@pytest.mark.ros
def test_setpoint_ns_publishes_into_the_axis(ros_context, processes) -> None:
    """``ptos setpoint --ns axis2`` publishes on /axis2/setpoint (its node in /axis2)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64

    from ptos_servo.processes import ptos_argv

    node = rclpy.create_node("axis2_listener", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    got: list[float] = []
    node.create_subscription(Float64, "/axis2/setpoint", lambda msg: got.append(msg.data), 10)
    driver = processes.start("setpoint", ptos_argv("setpoint", "1.25", "--ns", "axis2",
                                                   "--hold", "0.1"))
    deadline = time.monotonic() + 60
    while not got:
        assert time.monotonic() < deadline, "no set-point on /axis2/setpoint"
        executor.spin_once(timeout_sec=0.05)
    assert got == [1.25]
    assert driver.popen.wait(timeout=60) == 0
    assert node.count_publishers("/setpoint") == 0
    executor.shutdown()


#: Realtime axes on this loaded machine stall past the default 20 ms watchdogs; the latched
#: fault would ignore the set-point (as test_replay_live and ros_probe.SLACK do).
SLACK_YAML = """\
/**/controller:
  ros__parameters:
    encoder_timeout: 0.5
    following_error_window: .inf
/**/simulator:
  ros__parameters:
    command_timeout: 0.5
"""


@pytest.mark.realtime
@pytest.mark.ros
def test_realtime_axes_each_take_their_own_setpoints(tmp_path) -> None:
    """Realtime, two axes: each axis's driver waits for its own controller (in its namespace)
    and each controller takes only its own axis's set-points (behaviour, not timing: judged
    from the recorded controller_state set-points)."""
    from ptos_servo.bag.decode import read_topic_arrays
    from ptos_servo.workspace import default_configs

    (tmp_path / "slack.yaml").write_text(SLACK_YAML)
    configs = [w for path in (*default_configs(), tmp_path / "slack.yaml")
               for w in ("--config", str(path))]
    bag = tmp_path / "bag"
    result = subprocess.run(
        [*PTOS, "run", "--axes", "2", "--plant", "double_integrator", *configs,
         "--record", str(bag), "--log-dir", str(tmp_path / "logs"),
         "--setpoints", "--sequence 0 1.0 --hold 0.5", "--setpoints", "--sequence 0 -1.0 --hold 0.5"],
        capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout + result.stderr
    for axis, own in (("/axis1", 1.0), ("/axis2", -1.0)):
        setpoints = set(read_topic_arrays(bag, f"{axis}/controller_state", ["setpoint"])["setpoint"])
        assert own in setpoints and -own not in setpoints, (axis, sorted(setpoints))


def test_managed_bring_up_addresses_each_axis_controller() -> None:
    """``ptos run --managed --axes N`` drives the lifecycle of every axis's controller by
    its namespaced node name; the controllers start unconfigured."""
    import argparse

    from ptos_servo.cli import run

    assert run.controller_node("controller") == "/controller"
    assert run.controller_node("axis2.controller") == "/axis2/controller"
    parser = argparse.ArgumentParser()
    run.register(parser.add_subparsers())
    args = parser.parse_args(["run", "--axes", "2", "--managed", "--mode", "lockstep",
                              "--setpoints", "1.0"])
    controllers = [argv for name, argv in run.commands(args) if run.role(name) == "controller"]
    assert len(controllers) == 2 and all("autostart:=false" in argv for argv in controllers)
