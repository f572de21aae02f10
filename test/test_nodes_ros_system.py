"""The servo in a ROS system, over DDS: /diagnostics, joint selection, QoS overrides,
parameter files under a namespace (controller, simulator and probe nodes in process,
:mod:`loop_harness`; every wait is on a message or an event, bounded)."""

from __future__ import annotations

import time

import pytest
from ros_probe import SLACK

from ptos_servo.core.modes import Mode

pytestmark = pytest.mark.ros

FAULT, HOLD = Mode.FAULT, Mode.HOLD
DI = ("plant:=double_integrator", "motor_state_rate:=500.0")
OK, WARN, ERROR = 0, 1, 2


class Diagnostics:
    """/diagnostics as the probe receives it: the statuses by name, latest last."""

    def __init__(self, probe) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        self.statuses: dict[str, list] = {}
        probe.node.create_subscription(DiagnosticArray, "/diagnostics", self._on, 50)
        self.probe = probe

    def _on(self, msg) -> None:
        for status in msg.status:
            self.statuses.setdefault(status.name, []).append(status)

    def wait(self, name: str, condition, timeout: float, what: str):
        """The first status of ``name`` (received from now on) for which ``condition``."""
        start = len(self.statuses.get(name, []))
        found: list = []

        def seen() -> bool:
            found[:] = [s for s in self.statuses.get(name, [])[start:] if condition(s)]
            return bool(found)

        self.probe.spin_until(seen, timeout, what)
        return found[0]


def values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def level(status) -> int:
    return status.level[0] if isinstance(status.level, bytes) else int(status.level)


def test_diagnostics_report_a_latched_fault_with_its_first_time(loop) -> None:
    probe = loop.probe
    """The probe is the encoder, then goes silent: the encoder timeout latches, and
    /diagnostics says ERROR with the fault, when it was raised, the mode and the loop health."""
    from ptos_servo.supervision import FAULT_ENCODER_TIMEOUT

    diagnostics = Diagnostics(probe)
    loop.controller()
    name = "/controller: servo drive"
    # (a status published before the watchdog's first NO_ENCODER output is WARN: no sample)
    first = diagnostics.wait(name, lambda s: level(s) == ERROR, 30.0, "ERROR before any sample")
    assert first.message == "FAULT: no encoder sample since start"
    assert values(first)["mode"] == "FAULT"  # NO_ENCODER is shown before the first sample
    probe.await_first_answer(position=0.25)
    probe.spin_until(lambda: any(m.fault_bits & FAULT_ENCODER_TIMEOUT for _, m in probe.states),
                     10.0, "the encoder timeout")
    raised = next(m for _, m in probe.states if m.fault_bits & FAULT_ENCODER_TIMEOUT)
    t_raised = raised.header.stamp.sec + raised.header.stamp.nanosec * 1e-9
    status = diagnostics.wait(name, lambda s: "encoder timeout" in s.message, 10.0,
                              "ERROR: encoder timeout on /diagnostics")
    kv = values(status)
    assert level(status) == ERROR and status.message == "FAULT: encoder timeout"
    assert kv["mode"] == "FAULT" and status.hardware_id == "encoder"
    # raised on the node clock at the watchdog tick that published the fault state
    first_raised = float(kv["fault: encoder timeout"].split("=")[1].split()[0])
    assert abs(first_raised - t_raised) < 0.05, (kv, t_raised)
    assert kv["position [rad]"] == "0.25" and kv["target [rad]"] == "0.25"
    for key in ("samples (last 1 s)", "sample period p99 [ms]", "command latency p99 [ms]",
                "disturbance estimate d_hat [A]", "current margin to current_limit [A]"):
        assert key in kv
    later = diagnostics.wait(name, lambda s: True, 10.0, "the next diagnostics")
    assert values(later)["fault: encoder timeout"] == kv["fault: encoder timeout"]  # the first time
    assert values(later)["samples (last 1 s)"] == "0"


def test_diagnostics_of_a_running_loop_carry_d_hat_and_the_true_disturbance(loop) -> None:
    probe = loop.probe
    """Controller and simulator in lockstep (double integrator, T_L = 0.24 N m): both report
    at 1 Hz of wall time; holding, the controller's d_hat converges to the simulator's true
    disturbance -T_L / k_t = -0.337 A, and with no fault and the timing not judged (lockstep)
    both are OK."""
    diagnostics = Diagnostics(probe)
    loop.controller("use_sim_time:=true")
    loop.simulator(*DI, "load_torque:=0.24", "mode:=lockstep")
    probe.wait_holding()
    d_true = -0.24 / 0.712
    drive = diagnostics.wait(
        "/controller: servo drive",
        lambda s: values(s)["mode"] == "HOLD"
        and abs(float(values(s)["disturbance estimate d_hat [A]"]) - d_true) < 0.02 * abs(d_true),
        30.0, "the controller holding with d_hat within 2 % of the true disturbance")
    sim = diagnostics.wait("/simulator: motor simulator",
                           lambda s: int(values(s)["commands (last 1 s)"]) > 0, 20.0,
                           "the simulator's diagnostics with answered samples")
    assert float(values(sim)["disturbance (true) [A]"]) == pytest.approx(d_true, rel=1e-3)
    assert (level(drive), drive.message) == (OK, "HOLD")
    assert (level(sim), sim.message) == (OK, "lockstep, double_integrator")
    for status in (drive, sim):
        kv = values(status)
        assert int(kv["samples (last 1 s)"]) > 0
        assert float(kv["sample period p99 [ms]"]) > 0.0 and float(kv["command latency p99 [ms]"]) > 0.0
    assert sim.hardware_id == "simulated double_integrator"
    # the peak |i_q| of the last second: at least the holding current |d|, at most u_max
    margin = float(values(sim)["current limit margin [A]"])
    assert 2.7 - 1.5 - 1e-3 <= margin <= 2.7 + d_true + 0.05


@pytest.mark.realtime
def test_the_simulator_reports_the_command_timeout_when_the_controller_goes(loop) -> None:
    probe = loop.probe
    """Realtime loop; the controller stops: the simulator's i_q* drops to 0 A after
    command_timeout, and its /diagnostics say ERROR naming the fault."""
    diagnostics = Diagnostics(probe)
    controller = loop.controller(*SLACK)
    loop.simulator(*DI)
    probe.wait_holding()
    controller.interrupt()
    status = diagnostics.wait("/simulator: motor simulator", lambda s: level(s) == ERROR, 20.0,
                              "the simulator's ERROR")
    assert status.message == "FAULT: no i_q command within command_timeout: i_q* = 0"
    kv = values(status)
    assert kv["fault: no i_q command within command_timeout: i_q* = 0"].startswith("first raised at t = ")
    assert float(kv["applied i_q* [A]"]) == 0.0


def _joint_state(probe, names, positions):
    from sensor_msgs.msg import JointState

    msg = JointState(name=list(names), position=list(positions))
    msg.header.stamp = probe.node.get_clock().now().to_msg()
    return msg


def test_joint_name_selects_the_joint_and_an_absent_joint_is_no_sample(loop) -> None:
    probe = loop.probe
    """A two-joint JointState drives from the named joint; messages without it keep nothing
    alive: the encoder timeout latches although messages keep coming."""
    from ptos_servo.supervision import FAULT_ENCODER_TIMEOUT

    diagnostics = Diagnostics(probe)
    loop.controller("joint_name:=axis2", "encoder_timeout:=1.0")
    probe.spin_until(lambda: probe.encoder_pub.get_subscription_count() > 0, 30.0, "controller")
    deadline = time.monotonic() + 30.0
    while not any(m.mode == HOLD for _, m in probe.states):  # until the controller answers one
        assert time.monotonic() < deadline, "the controller answered no sample"
        probe.encoder_pub.publish(_joint_state(probe, ["axis1", "axis2"], [5.0, 1.25]))
        probe.spin_for(0.05)
    held = next(m for _, m in probe.states if m.mode == HOLD)
    assert held.position == 1.25 and held.setpoint == 1.25  # axis2, not position[0]
    n = len(probe.states)
    sent = []
    deadline = time.monotonic() + 20.0
    while not any(m.fault_bits & FAULT_ENCODER_TIMEOUT for _, m in probe.states[n:]):
        assert time.monotonic() < deadline, "no encoder timeout without the joint"
        msg = _joint_state(probe, ["axis1"], [5.0])
        sent.append(msg.header.stamp)
        probe.encoder_pub.publish(msg)
        probe.spin_for(0.005)
    answered = {(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in probe.states[n:]}
    assert not answered & {(s.sec, s.nanosec) for s in sent}  # none of them was a sample
    assert all(m.position != 5.0 for _, m in probe.states)
    status = diagnostics.wait("/controller: servo drive", lambda s: level(s) == ERROR, 10.0,
                              "ERROR on /diagnostics")
    assert "encoder timeout" in status.message and values(status)["encoder joint"] == "axis2"
    assert status.hardware_id == "axis2"


def test_a_best_effort_joint_states_driver_connects_only_with_the_qos_override(loop) -> None:
    probe = loop.probe
    """A JointState driver on /joint_states with the sensor-data QoS (best effort), the
    controller remapped to it (``-r encoder:=/joint_states``): without an override the
    controller's reliable subscription is incompatible (the publisher's event says so, and
    nothing matches); with ``qos_overrides./joint_states.subscription.reliability:=best_effort``
    the loop closes."""
    from rclpy.event_handler import PublisherEventCallbacks
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    incompatible: list = []
    events = PublisherEventCallbacks(incompatible_qos=incompatible.append)
    publisher = probe.node.create_publisher(JointState, "/joint_states", qos_profile_sensor_data,
                                            event_callbacks=events)
    remap = ("-r", "encoder:=/joint_states")
    plain = loop.controller(extra=remap)
    probe.spin_until(lambda: bool(incompatible), 30.0, "the incompatible-QoS event")
    assert "RELIABILITY" in incompatible[-1].last_policy_kind.name
    assert probe.node.count_subscribers("/joint_states") == 1  # in the graph,
    assert publisher.get_subscription_count() == 0  # yet not matched
    plain.interrupt()
    probe.spin_until(lambda: probe.node.count_subscribers("/joint_states") == 0, 20.0,
                     "the controller gone")

    loop.controller("qos_overrides./joint_states.subscription.reliability:=best_effort", extra=remap)
    probe.spin_until(lambda: publisher.get_subscription_count() == 1, 30.0, "a matched controller")
    deadline = time.monotonic() + 30.0
    while True:  # a best-effort sample may be lost while the match completes: until answered
        msg = _joint_state(probe, ["rotor"], [0.5])
        publisher.publish(msg)
        try:
            probe.spin_until(lambda: any(m.header.stamp == msg.header.stamp for _, m in probe.states[-5:]),
                             0.1, "an answer")
            break
        except TimeoutError:
            assert time.monotonic() < deadline, "no answer to a best-effort encoder with the override"
    answer = next(m for _, m in probe.states if m.header.stamp == msg.header.stamp)
    assert answer.position == 0.5 and answer.mode == HOLD


def test_the_parameter_files_apply_under_a_namespace(loop, tmp_path) -> None:
    probe = loop.probe
    """``-r __ns:=/axis1``: a file keyed ``/**/controller`` still applies (the shipped ones
    are keyed so), and the diagnostics name the namespaced node."""
    from rcl_interfaces.srv import GetParameters

    from ptos_servo.workspace import default_configs

    extra = tmp_path / "axis.yaml"
    extra.write_text("/**/controller:\n  ros__parameters:\n    zeta: 0.7\n    joint_name: axis1\n")
    loop.controller(configs=[*default_configs(), extra], extra=("-r", "__ns:=/axis1"))
    diagnostics = Diagnostics(probe)
    status = diagnostics.wait("/axis1/controller: servo drive", lambda s: True, 30.0,
                              "/axis1/controller on /diagnostics")
    assert level(status) == ERROR and values(status)["encoder joint"] == "axis1"
    client = probe.node.create_client(GetParameters, "/axis1/controller/get_parameters")
    probe.spin_until(client.service_is_ready, 20.0, "/axis1/controller/get_parameters")
    future = client.call_async(GetParameters.Request(names=["zeta", "b", "joint_name"]))
    probe.spin_until(future.done, 10.0, "the get_parameters response")
    zeta, b, joint = future.result().values
    assert (zeta.double_value, b.double_value, joint.string_value) == (0.7, 1120.0, "axis1")


def test_qos_overrides_from_a_parameter_file_reach_every_loop_topic(ros_context, tmp_path) -> None:
    """doc/ros-interface.md's file form (nested ``qos_overrides`` under ``/**/controller``), in the
    namespace /axis1: encoder, setpoint (the inbox's reader) and iq_command take it."""
    from rclpy.qos import HistoryPolicy, ReliabilityPolicy

    from ptos_servo.nodes.controller import ControllerNode

    params = tmp_path / "qos.yaml"
    params.write_text(
        "/**/controller:\n  ros__parameters:\n    joint_name: axis2\n    qos_overrides:\n"
        "      /axis1/encoder:\n        subscription: {reliability: best_effort, depth: 5}\n"
        "      /axis1/setpoint:\n        subscription: {reliability: best_effort}\n"
        "      /axis1/iq_command:\n        publisher: {history: keep_last, depth: 7}\n")
    node = ControllerNode(context=ros_context, namespace="/axis1",
                          cli_args=["--ros-args", "--params-file", str(params)])
    try:
        encoder = node._encoder_sub.qos_profile
        assert (encoder.reliability, encoder.depth) == (ReliabilityPolicy.BEST_EFFORT, 5)
        assert node._setpoint_sub.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        command = node._command_pub.qos_profile
        assert (command.history, command.depth, command.reliability) == (
            HistoryPolicy.KEEP_LAST, 7, ReliabilityPolicy.RELIABLE)
        assert node.get_parameter("joint_name").value == "axis2"
        parameter = node.get_parameter("qos_overrides./axis1/setpoint.subscription.reliability")
        assert parameter.value == "best_effort"
    finally:
        node.destroy_node()


@pytest.mark.parametrize("name, entities", [
    ("controller", {"/encoder.subscription", "/setpoint.subscription", "/iq_command.publisher"}),
    ("simulator", {"/encoder.publisher", "/iq_command.subscription"})])
def test_the_loop_topics_and_only_they_take_qos_overrides(name, entities, ros_context) -> None:
    import importlib

    module = importlib.import_module(f"ptos_servo.nodes.{name}")
    node = getattr(module, f"{name.capitalize()}Node")(context=ros_context)
    try:
        declared = {p for p in node.list_parameters([], 0).names if p.startswith("qos_overrides.")}
        assert declared == {f"qos_overrides.{e}.{policy}" for e in entities
                            for policy in ("history", "depth", "reliability")}
    finally:
        node.destroy_node()
