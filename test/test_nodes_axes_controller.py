"""The axes controller node: one JointState of N joints in, one CurrentCommands out per sample,
in lockstep against N simulated plants (the test is the bus: /clock, then the sample, then
it waits for the answer); the commands are those of N single-axis drive loops, bit for bit;
a fault of one joint latches that axis only."""

from __future__ import annotations

import math

import pytest

from ptos_servo.core.params import PtosParams
from ptos_servo.drive.loop import ControlLoop
from ptos_servo.supervision import FAULT_ENCODER_NONFINITE, SupervisionParams
from ptos_sim.delayed import DelayedCommand
from ptos_sim.double_integrator import DoubleIntegrator

JOINTS = ["j0", "j1", "j2"]
TARGETS = [2 * math.pi, -math.pi, 1.0]
SAMPLES = 150
BROKEN = ("j1", 60)  # a non-finite reading of j1 at sample 60
T = 0.002
DELAY = T


def _plants():
    out = []
    for _ in JOINTS:
        plant = DelayedCommand(DoubleIntegrator(b=1120.0, u_max=1.5), DELAY)
        plant.reset()
        out.append(plant)
    return out


def _expected():
    """The single-axis drive loops on the same plants and readings."""
    params, safety = PtosParams(input_delay=DELAY), SupervisionParams()
    commands = []
    for i, joint in enumerate(JOINTS):
        loop = ControlLoop(params, safety, 0.0)
        loop.setpoint(TARGETS[i], 0.0)
        plant = _plants()[i]
        axis = []
        for k in range(SAMPLES):
            y = plant.encoder_position()
            if (joint, k) == BROKEN:
                y = math.nan
            out = loop.on_sample(y, k * T, k * T)
            axis.append((out.u_applied, out.fault_bits))
            plant.advance(out.u_applied, T)
        commands.append(axis)
    return commands


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_one_process_answers_every_sample_of_every_joint(ros_context) -> None:
    import rclpy
    from ptos_msgs.msg import ControllerState, CurrentCommands
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from ptos_servo.nodes.axes_controller import AxesControllerNode
    from ptos_servo.nodes.qos import LOOP_QOS

    node = AxesControllerNode(context=ros_context, parameter_overrides=[
        Parameter("joint_names", Parameter.Type.STRING_ARRAY, JOINTS),
        Parameter("input_delay", Parameter.Type.DOUBLE, DELAY),
        Parameter("use_sim_time", Parameter.Type.BOOL, True)])
    bus = rclpy.create_node("bus", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(bus)
    answers: dict[int, CurrentCommands] = {}
    states: list[ControllerState] = []

    def spin_until(done, what, timeout=20.0):
        import time

        end = time.monotonic() + timeout
        while not done():
            assert time.monotonic() < end, f"timed out waiting for {what}"
            executor.spin_once(timeout_sec=0.01)

    try:
        clock = bus.create_publisher(Clock, "/clock", 10)
        encoder = bus.create_publisher(JointState, "encoder", 10)
        setpoints = [bus.create_publisher(Float64, f"{j}/setpoint", 10) for j in JOINTS]
        bus.create_subscription(
            CurrentCommands, "iq_commands",
            lambda m: answers.setdefault(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m),
            LOOP_QOS)
        bus.create_subscription(ControllerState, "j1/controller_state", states.append, LOOP_QOS)
        spin_until(lambda: all(p.get_subscription_count() for p in (encoder, clock, *setpoints))
                   and bus.count_publishers("iq_commands"), "discovery")
        for pub, r in zip(setpoints, TARGETS):
            pub.publish(Float64(data=r))
        spin_until(lambda: all(node._group.loops[j].target == r for j, r in zip(JOINTS, TARGETS)),
                   "the set-points taken")
        plants = _plants()
        expected = _expected()
        for k in range(SAMPLES):
            ns = k * 2_000_000
            stamp = rclpy.time.Time(nanoseconds=ns).to_msg()
            clock.publish(Clock(clock=stamp))
            msg = JointState(name=JOINTS, position=[p.encoder_position() for p in plants])
            if k == BROKEN[1]:
                msg.position[JOINTS.index(BROKEN[0])] = math.nan
            msg.header.stamp = stamp
            encoder.publish(msg)
            spin_until(lambda: ns in answers, f"the answer to sample {k}")
            answer = answers[ns]
            assert list(answer.joint_names) == JOINTS
            for i, plant in enumerate(plants):
                assert answer.iq[i] == expected[i][k][0], (k, JOINTS[i])
                plant.advance(answer.iq[i], T)
        # j1 latched at its fault, the others moved to their targets
        assert all(u == 0.0 for u, _ in expected[1][BROKEN[1]:])
        spin_until(lambda: len(states) >= SAMPLES, "j1's controller_state")
        assert states[-1].fault_bits == FAULT_ENCODER_NONFINITE
        for i in (0, 2):
            assert abs(plants[i].position - TARGETS[i]) < 0.01 * abs(TARGETS[i])
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        bus.destroy_node()
