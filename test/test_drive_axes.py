"""One controller process for every joint of a bus (drive.axes.AxisGroup): every sample of N
joints answered in lockstep against N simulated plants, each axis exactly the drive loop of
a single-axis controller, a fault latching only its own axis."""

import math

import numpy as np
import pytest

from ptos_servo.core.params import PtosParams
from ptos_servo.drive.axes import AxisGroup, check_joint_names
from ptos_servo.drive.loop import ControlLoop
from ptos_servo.drive.state import MODE_FAULT
from ptos_servo.errors import ParameterError
from ptos_servo.supervision import FAULT_ENCODER_NONFINITE, FAULT_ENCODER_TIMEOUT, SupervisionParams
from ptos_sim.delayed import DelayedCommand
from ptos_sim.double_integrator import DoubleIntegrator

P = PtosParams(input_delay=0.002)  # a bus: each command acts at the next SYNC
T = P.T
S = SupervisionParams()
JOINTS = ("x", "y", "z", "a")
TARGETS = {"x": 2 * math.pi, "y": -math.pi, "z": 0.5, "a": 4 * math.pi}


def _plants(loads=(0.0, 0.2, -0.1, 0.3)):
    plants = {}
    for joint, load in zip(JOINTS, loads):
        plant = DelayedCommand(DoubleIntegrator(b=P.b, u_max=P.u_max, disturbance=load), T)
        plant.reset()
        plants[joint] = plant
    return plants


def _run(samples, broken=None, group=None, loads=(0.0, 0.2, -0.1, 0.3)):
    """Lockstep: one JointState of every joint per cycle, the commands to the plants."""
    group = group or AxisGroup(JOINTS, P, S, 0.0)
    for joint, r in TARGETS.items():
        group.loops[joint].setpoint(r, 0.0)
    plants = _plants(loads)
    trace = {j: [] for j in JOINTS}
    for k in range(samples):
        positions = [plants[j].encoder_position() for j in JOINTS]
        if broken is not None and k == broken[1]:
            positions[JOINTS.index(broken[0])] = math.nan
        outputs = group.on_message(JOINTS, positions, k * T, k * T)
        assert [j for j, _ in outputs] == list(JOINTS)  # every sample answered, every axis
        for joint, out in outputs:
            assert out.command
            trace[joint].append(out)
            plants[joint].advance(out.u_applied, T)
    return group, plants, trace


def test_every_axis_is_the_single_axis_drive_loop_bit_for_bit():
    _, plants, trace = _run(300)
    for joint, load in zip(JOINTS, (0.0, 0.2, -0.1, 0.3)):
        loop = ControlLoop(P, S, 0.0)
        loop.setpoint(TARGETS[joint], 0.0)
        plant = DelayedCommand(DoubleIntegrator(b=P.b, u_max=P.u_max, disturbance=load), T)
        plant.reset()
        for k in range(300):
            out = loop.on_sample(plant.encoder_position(), k * T, k * T)
            assert out == trace[joint][k]
            plant.advance(out.u_applied, T)
        assert abs(plants[joint].position - TARGETS[joint]) < 1e-3 * abs(TARGETS[joint])


def test_a_fault_latches_its_axis_only():
    group, plants, trace = _run(300, broken=("y", 50))
    assert trace["y"][50].fault_bits == FAULT_ENCODER_NONFINITE
    assert all(o.mode == MODE_FAULT and o.u_applied == 0.0 for o in trace["y"][50:])  # latched
    for joint in ("x", "z", "a"):
        assert all(o.fault_bits == 0 for o in trace[joint])
        assert abs(plants[joint].position - TARGETS[joint]) < 1e-3 * abs(TARGETS[joint])
    # its own reset: the axis holds where it is, the others untouched
    accepted, _ = group.loops["y"].reset_fault(300 * T)
    assert accepted and group.loops["x"].faults == 0


def test_a_joint_missing_from_the_messages_times_out_alone():
    group = AxisGroup(JOINTS, P, S, 0.0)
    for k in range(20):
        group.on_message(JOINTS, [0.0] * 4, k * T, k * T)
    names = ("x", "z", "a")  # y no longer sent
    t = 20 * T
    while t < 20 * T + 2 * S.encoder_timeout:
        assert [j for j, _ in group.on_message(names, [0.0] * 3, t, t)] == list(names)
        group.watchdog(t)
        t += T
    assert group.loops["y"].faults == FAULT_ENCODER_TIMEOUT
    assert group.missing("y") > 0
    assert all(group.loops[j].faults == 0 for j in names)


def test_joint_names_are_checked():
    assert check_joint_names(["a", "b_2"]) == ("a", "b_2")
    for bad in ([], ["a", "a"], ["1a"], ["a/b"]):
        with pytest.raises(ParameterError, match="joint_names"):
            check_joint_names(bad)


def test_quick_stop_brakes_every_axis():
    group, plants, _ = _run(40, loads=(0.0,) * 4)  # mid-move, no load (0 A holds no load)
    bound = group.quick_stop(40 * T)
    assert bound == S.quick_stop_time
    k = 40
    while not group.stop_done():
        positions = [plants[j].encoder_position() for j in JOINTS]
        for joint, out in group.on_message(JOINTS, positions, k * T, k * T):
            plants[joint].advance(out.u_applied, T)
        k += 1
        assert k * T < 40 * T + bound + 3 * T
    assert all(abs(plants[j].speed) < 1.0 for j in JOINTS)  # rad/s
    assert np.isfinite([plants[j].position for j in JOINTS]).all()
