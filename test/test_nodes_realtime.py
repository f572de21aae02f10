"""Real-time closed loop and the safety behaviour of the nodes, over DDS.

As processes: the installed ``controller`` and ``simulator`` executables as ``ros2 run``
starts them (the realtime move, Ctrl-C's last 0 A), a SIGKILLed controller, and the
latched faults of a realtime loop whose encoder is lost and restarted (a realtime loop in
one process shares its interpreter's lock with the probe: a stall of a loaded machine then
trips the encoder timeout the test changes at run time). In process (:mod:`loop_harness`):
the held rotor without a controller.
"""

from __future__ import annotations

import math
import os
import signal
import time
from typing import Callable

import numpy as np
import pytest
from ros_helpers import wait_for_line
from ros_probe import (PMSM_CONFIG, PTOS_CONFIG, SLACK, loop_timing, probe,  # noqa: F401 (fixture)
                       ptos_node_argv)

from ptos_servo.core.modes import Mode
from ptos_servo.workspace import default_configs, install_base

pytestmark = [pytest.mark.ros, pytest.mark.realtime]

PLANT = "pmsm"
FAULT = Mode.FAULT
#: the encoder timeout of the restart test [s]: the default 20 ms, and 0.1 s too, latch at
#: this loaded machine's stalls (issue 11; a realtime simulator at 300 of its 500 samples a
#: second was seen) before the simulator is killed; SLACK's value; the detection bound is the same
TIMEOUT = 0.5


def key(msg) -> tuple[int, int]:
    """A message's header stamp as (sec, nanosec)."""
    return msg.header.stamp.sec, msg.header.stamp.nanosec


def answered(probe, after: tuple[int, int]) -> Callable[[], list]:
    """A function listing the controller_state received from now on that answer an encoder
    sample stamped after ``after`` (the samples of a publisher started later): the
    controller's own word that its subscription gets that publisher's samples."""
    first = len(probe.states)
    samples: set = set()
    states: dict = {}
    seen = [len(probe.encoders), first]

    def answers() -> list:
        samples.update(k for _, m in probe.encoders[seen[0]:] if (k := key(m)) > after)
        states.update((key(m), m) for _, m in probe.states[seen[1]:])
        seen[:] = len(probe.encoders), len(probe.states)
        return [states[k] for k in states.keys() & samples]

    return answers


def executable_argv(name: str, *params: str) -> list[str]:
    """The installed executable ``name`` (``controller``, ``simulator``) as ``ros2 run
    ptos_servo NAME --ros-args --params-file ... -p ...`` starts it."""
    executable = install_base() / "ptos_servo" / "lib" / "ptos_servo" / name
    assert executable.is_file(), f"{executable} missing: run make setup"
    return [str(executable), "--ros-args", *(w for f in default_configs() for w in ("--params-file", str(f))),
            *(w for p in params for w in ("-p", p))]


def offline_settling(target: float) -> float:
    from ptos_servo.core.metrics import move_metrics
    from ptos_servo.core.params import PtosParams
    from ptos_servo.closedloop.simulate import simulate
    from ptos_sim.params import PmsmConfig
    from ptos_sim.stepping import SimulatorSettings, make_plant

    plant, _ = make_plant(SimulatorSettings(plant=PLANT), PmsmConfig.from_yaml(PMSM_CONFIG))
    plant.reset()
    trace = simulate(PtosParams.from_yaml(PTOS_CONFIG), plant, target, 0.4)
    return move_metrics(trace.t, trace.y_meas, target, y0=0.0).settling_time


#: Samples in a row inside the 2 % band that end the wait for a realtime move (50 ms).
INSIDE_SAMPLES = 25


def _on_time(probe, run: dict, first_state: int) -> tuple[bool, str]:
    """:func:`ros_probe.loop_timing` of the probe's record from ``first_state``."""
    stamps = [key(m) for _, m in probe.states[first_state:]]
    sent = {key(m): ns for (_, m), ns in zip(probe.commands, probe.source_ns["iq_command"])}
    delays = [sent[k] * 1e-9 - (k[0] + k[1] * 1e-9) for k in stamps if k in sent]
    return loop_timing(run["t"], delays)


def test_realtime_loop_settles_like_offline_and_ctrl_c_sends_0_A(processes, probe) -> None:
    """A 2 pi move on the realtime PMSM loop settles and holds; when the loop kept its timing
    (a quiet machine) its settling time is the offline simulation's within 10 %. A loaded
    machine's stalls are extra loop delays (settling 0.22-0.68 s seen for 0.133 s): the
    move must then still settle, which is the realtime loop's behaviour; its exact figures are
    lockstep's to reproduce (test_nodes_lockstep)."""
    from ptos_servo.core.metrics import BAND, move_metrics

    controller = processes.start("controller", executable_argv("controller", *SLACK))
    processes.start("simulator", executable_argv("simulator", f"plant:={PLANT}"))
    probe.wait_holding()  # on the simulator's samples (before them: NO_ENCODER)
    target = 2 * math.pi
    probe.publish_setpoint(target)
    probe.spin_until(lambda: probe.states[-1][1].setpoint == target, 30.0, "the set-point")
    start = len(probe.states) - 1
    while probe.states[start - 1][1].setpoint == target:
        start -= 1
    band = BAND * target

    def settled() -> bool:
        last = probe.states[-INSIDE_SAMPLES:]
        return len(probe.states) - start > INSIDE_SAMPLES and all(
            abs(m.position - target) <= band for _, m in last)

    probe.spin_until(settled, 20.0, "the move to settle and hold")
    run = probe.state_arrays(start)
    assert not (run["mode"] == FAULT).any()
    measured = move_metrics(run["t"], run["y"], target, start=run["t"][0], y0=0.0).settling_time
    reference = offline_settling(target)
    on_time, timing = _on_time(probe, run, start)
    # every cycle of the move answered a sample; its latency (the controller's share of the
    # input delay, ControllerState.command_latency) is a positive time on the system clock
    latency = run["latency"]
    assert np.isfinite(latency).all() and (latency > 0.0).all(), latency[~(latency > 0.0)]
    print(f"realtime 2 pi move: settling {measured:.4f} s, offline {reference:.4f} s; {timing}; "
          f"command latency p50/p99 {np.percentile(latency, 50) * 1e3:.2f}/"
          f"{np.percentile(latency, 99) * 1e3:.2f} ms")
    assert math.isfinite(measured), timing
    if on_time:
        assert measured == pytest.approx(reference, rel=0.10), (measured, reference, timing)

    # Ctrl-C: the last command the controller sends is 0 A, and it exits cleanly
    n = len(probe.commands)
    assert processes.stop(controller, timeout=5.0) == 0
    probe.spin_for(0.2)
    assert len(probe.commands) > n
    assert probe.commands[-1][1].iq == 0.0


# the tests that SIGKILL a node come before the first in-process one: the module's rclpy
# context, once created, would know a SIGKILLed writer until its DDS lease expires, and hand
# a late-joining reader of a later test that writer's last samples (loop_harness)
def test_killed_controller_leaves_the_motor_at_0_A(processes, probe) -> None:
    """The double integrator reports the applied i_q* itself, so 0 A is checked exactly."""
    controller = processes.start("controller", ptos_node_argv("controller", *SLACK))
    processes.start("simulator", ptos_node_argv(
        "simulator", "plant:=double_integrator", "load_torque:=0.1", "motor_state_rate:=500.0"))
    probe.wait_holding()
    probe.publish_setpoint(1.0)
    # settled at 1 rad, holding against 0.1 N m with i_q = 0.1 / 0.712 = 0.14 A (the hold
    # before the move takes the same current: the position tells the two apart)
    holding = 0.1 / 0.712

    def settled() -> bool:
        return (len(probe.motor) > 0 and abs(probe.motor[-1][1].angle - 1.0) < 0.01
                and abs(probe.motor[-1][1].iq - holding) < 0.03)

    probe.spin_until(settled, 10.0, "the holding current at 1 rad")
    killed = time.time()  # the realtime simulator stamps motor_state on the system clock
    os.killpg(controller.popen.pid, signal.SIGKILL)

    def after() -> list[float]:
        """i_q of the motor states stamped after the kill, by the simulator's own stamps (a
        probe that falls behind receives earlier ones after the kill too)."""
        return [m.iq for _, m in probe.motor
                if m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 > killed]

    def zeros_at_end() -> int:
        currents = after()
        return len(currents) - next((i for i in range(len(currents), 0, -1) if currents[i - 1] != 0.0), 0)

    # the simulator's command watchdog (command_timeout 20 ms) takes the last command away;
    # when it runs, and which of the controller's last commands it still applies after the
    # kill, depend on when this loaded machine runs it (its own stalls trip and clear the
    # watchdog before the kill, and the controller answers them). So the judgement is the
    # sequence: commands the controller sent (nothing new), then 0 A from then on. A command
    # the probe received, or a holding one: the last message of a SIGKILLed writer can reach
    # the simulator and never the probe (seen on a quiet machine)
    probe.spin_until(lambda: zeros_at_end() > 20, 30.0, "0 A after the kill")
    currents = after()
    first_zero = currents.index(0.0)
    received = {m.iq for _, m in probe.commands}
    assert all(iq in received or abs(iq - holding) < 0.03 for iq in currents[:first_zero]), (
        currents[:first_zero])
    assert set(currents[first_zero:]) == {0.0}, currents[first_zero:]


def test_encoder_faults_latch_until_reset_and_a_killed_simulator_is_a_timeout(processes, probe) -> None:
    """Every fault latches (0 A, bits kept) until ~/reset_fault, which is
    refused while the cause persists; after a reset the axis holds where it is; a SIGKILLed
    simulator is an encoder timeout within 20 ms of it, 0 A. (That the returning samples of
    a restarted encoder do not resume the old move is test_drive_loop's rule; the wiring of
    a new encoder publisher answered, latched, reset and held is the middle of this test.)"""
    from ptos_servo.supervision import (FAULT_ENCODER_JUMP, FAULT_ENCODER_NONFINITE,
                                        FAULT_ENCODER_TIMEOUT)

    # a slow test-side encoder first: a long timeout, set to the default 20 ms later; the
    # probe's samples do not move while current flows (a frozen encoder, which the following
    # error and stall monitors catch: test_nodes_drive), so those are off here, and so is the
    # sample-rate check (the probe samples far slower than 1/T)
    controller = processes.start("controller", ptos_node_argv(
        "controller", "position_max:=50.0", "encoder_timeout:=2.0", "stall_time:=60.0",
        "following_error_window:=.inf", "sample_rate_tolerance:=.inf"))
    # the probe is the encoder first: good, NaN and jumping samples
    clock = probe.node.get_clock()

    def sample(y: float):
        """Publish one encoder sample; return the (state, command) answering it."""
        msg = JointState(name=["rotor"], position=[y])
        msg.header.stamp = clock.now().to_msg()
        probe.encoder_pub.publish(msg)

        def answer(store):
            return next((m for _, m in reversed(store) if m.header.stamp == msg.header.stamp), None)

        probe.spin_until(lambda: answer(probe.states) and answer(probe.commands), 5.0,
                         "the controller's answer")
        return answer(probe.states), answer(probe.commands)

    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState

    probe.spin_until(lambda: probe.encoder_pub.get_subscription_count() > 0, 30.0, "controller")
    probe.spin_until(lambda: probe.node.count_publishers("iq_command") > 0, 30.0, "iq_command")
    probe.await_first_answer()  # the controller's writers matched the probe's readers

    def taken(y: float, old: float):
        """Samples at y until the answer's set-point is no longer ``old`` (the controller took
        the set-point published before); return that (state, command)."""
        deadline = time.monotonic() + 10.0
        while (answer := sample(y))[0].setpoint == old:
            assert time.monotonic() < deadline, f"the set-point did not replace {old} in 10 s"
        return answer

    probe.publish_setpoint(60.0)  # outside the soft limit: clamped to it
    state, _ = taken(0.0, old=0.0)  # from holding the first sample's 0 rad
    assert state.setpoint == 50.0
    probe.publish_setpoint(1.0)
    state, _ = taken(0.0, old=50.0)
    assert state.setpoint == 1.0
    for bad in (math.nan, math.inf):  # rejected: non-finite
        probe.setpoint_pub.publish(probe._float(data=bad))
    # until the controller's reader has acknowledged them (then the next sample takes them),
    # every answer keeps 1 rad
    deadline = time.monotonic() + 10.0
    while not probe.setpoint_pub.wait_for_all_acked(Duration(seconds=0)):
        assert sample(0.0)[0].setpoint == 1.0 and time.monotonic() < deadline
    state, command = sample(0.0)
    assert (state.setpoint, state.fault_bits) == (1.0, 0)
    assert command.iq > 0.0
    state, command = sample(math.nan)
    assert (state.mode, state.fault_bits, state.u_applied) == (FAULT, FAULT_ENCODER_NONFINITE, 0.0)
    assert command.iq == 0.0
    response = probe.reset_fault()  # the last sample is still NaN
    assert not response.success and "non-finite" in response.message
    state, command = sample(0.0)  # good again: still latched
    assert (state.mode, state.fault_bits, command.iq) == (FAULT, FAULT_ENCODER_NONFINITE, 0.0)
    assert probe.reset_fault().success
    state, command = sample(0.002)
    assert (state.mode, state.fault_bits, state.setpoint) == (Mode.HOLD, 0, 0.002)  # holds where it is
    probe.publish_setpoint(1.0)
    state, command = taken(0.002, old=0.002)
    assert state.setpoint == 1.0 and command.iq > 0.0
    # 10,000 rad: more than max_speed (1000 rad/s) allows over any gap short of the encoder
    # timeout (2 s); 100 rad passed as possible after a 0.1 s stall of this loaded machine
    state, command = sample(1e4)
    assert (state.mode, state.fault_bits, command.iq) == (FAULT, FAULT_ENCODER_JUMP, 0.0)

    # the simulator takes over (the probe stops being an encoder); still latched until reset
    probe.drop_encoder_pub()
    # no publisher on encoder now: no sample can come. The reset judges the controller's view,
    # which learns of the drop from DDS some time later: wait for its own word first
    wait_for_line(controller, lambda line: line.endswith("encoder publishers: 0"), 30.0,
                  "that the probe's encoder publisher left")
    response = probe.reset_fault()
    assert not response.success and "timeout" in response.message, response.message
    sim = processes.start("simulator", ptos_node_argv("simulator", f"plant:={PLANT}"))
    # until the controller answers the simulator's samples (the probe seeing them, or its
    # own samples, tell nothing about the controller's subscription matching the simulator)
    answers = answered(probe, after=key(state))
    probe.spin_until(lambda: len(answers()) > 50, 30.0, "the controller's answers to the simulator")
    # latched: the jump (and the timeout while no encoder published)
    assert probe.states[-1][1].mode == FAULT and probe.states[-1][1].fault_bits & FAULT_ENCODER_JUMP
    assert probe.reset_until_accepted().success
    n = len(probe.states)
    # holding where it is: the target is the first sample's position after the reset (the
    # new simulator's 0 rad), never the old move's 1 rad. Holding in the linear zone (mode 3)
    # is asserted only when the loop kept its timing: a loop starved of CPU leaves a hold
    # current applied between late commands, and the axis may leave the zone while it holds
    probe.spin_until(lambda: sum(m.mode != FAULT for _, m in probe.states[n:]) > 20, 10.0,
                     "states after the reset")
    held = [m for _, m in probe.states[n:] if m.mode != FAULT]
    assert {m.setpoint for m in held} == {held[0].setpoint} and abs(held[0].setpoint) < 0.01, \
        probe.recent_states()
    on_time, timing = _on_time(probe, probe.state_arrays(n), n)
    if on_time:
        probe.spin_until(lambda: probe.states[-1][1].mode == 3, 10.0,
                         f"holding on the simulator's samples ({timing})")
    for values, word in (({"alpha": 1.5}, "alpha"), ({"omega_o": 1000.0}, "omega_o"),
                         ({"T": 0.001}, "read-only"), ({"position_min": 60.0}, "position_min")):
        [result] = probe.set_parameters("controller", **values)
        assert not result.successful and word in result.reason, (values, result.reason)
    assert probe.set_parameters("controller", zeta=0.7)[0].successful
    assert probe.set_parameters("controller", encoder_timeout=TIMEOUT)[0].successful
    probe.publish_setpoint(1.0)
    n = len(probe.states)
    # the loop keeps running: the next 0.3 s of samples (150) without a fault, the set-point in
    probe.spin_until(lambda: len(probe.states) > n + 150, 10.0, "0.3 s of samples after the changes")
    assert all(m.mode != FAULT for _, m in probe.states[n:]), probe.recent_states()
    probe.spin_until(lambda: probe.states[-1][1].setpoint == 1.0, 10.0, "the set-point 1 rad")
    assert all(m.mode != FAULT for _, m in probe.states[n:]), probe.recent_states()

    # kill the simulator: FAULT and 0 A within 20 ms of the timeout
    os.killpg(sim.popen.pid, signal.SIGKILL)
    sim.popen.wait(timeout=5.0)
    killed = len(probe.states)
    probe.spin_until(lambda: any(m.mode == FAULT for _, m in probe.states[killed:]), TIMEOUT + 2.0,
                     "the controller's FAULT")
    last_sample = probe.encoders[-1]
    faulted = next(i for i in range(killed, len(probe.states)) if probe.states[i][1].mode == FAULT)
    received, fault = probe.states[faulted]
    assert fault.fault_bits == FAULT_ENCODER_TIMEOUT and fault.u_applied == 0.0
    # the controller's reaction on its own clock (the watchdog stamps the fault with it; the
    # simulator stamps its samples on the same system clock), not the probe's delivery delays
    reaction = (fault.header.stamp.sec - last_sample[1].header.stamp.sec
                + (fault.header.stamp.nanosec - last_sample[1].header.stamp.nanosec) * 1e-9)
    assert reaction <= TIMEOUT + 0.020, (reaction, received - last_sample[0])
    # every command from the fault on (by stamps: the probe may take a burst of commands
    # after the state that came later) is 0 A
    from_fault = [m.iq for _, m in probe.commands if key(m) >= key(fault)]
    assert from_fault == pytest.approx([0.0] * len(from_fault))
    assert not probe.reset_fault().success  # no encoder: the cause persists


def test_rotor_is_held_until_the_first_command(loop, capfd) -> None:
    """Realtime, T_L = 0.24 N m and no controller: the holding brake keeps the rotor at 0;
    the encoder still publishes every period and no command-timeout fault is raised."""
    probe = loop.probe
    simulator = loop.simulator("plant:=pmsm", "load_torque:=0.24", "motor_state_rate:=500.0")
    # each of the probe's readers matches on its own (motor_state's was seen later than the
    # encoder's, with no motor_state yet at 150 samples): wait for both topics
    probe.spin_until(lambda: len(probe.encoders) > 150 and len(probe.motor) > 50, 30.0,
                     "0.3 s of encoder samples and 0.1 s of motor_state")
    assert {m.position[0] for _, m in probe.encoders} == {0.0}
    assert {m.speed for _, m in probe.motor} == {0.0}
    simulator.interrupt()
    assert "FAULT" not in capfd.readouterr().err


def test_a_late_transient_local_reader_gets_the_loop_history(processes, probe) -> None:
    """The loop's writers keep their last LOOP_DEPTH samples for a reader they match late
    (a recorder on a busy machine, nodes.qos.LOOP_QOS): a transient-local reader created
    once the simulator has published for a while receives samples stamped before it
    existed; the probe's volatile readers get no history (only what came after them)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from ptos_servo.nodes.qos import LOOP_DEPTH

    processes.start("simulator", ptos_node_argv("simulator", "plant:=double_integrator"))
    probe.spin_until(lambda: len(probe.encoders) > 150, 30.0, "0.3 s of encoder samples")
    created = time.time_ns()
    late: list[int] = []
    qos = QoSProfile(depth=LOOP_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    probe.node.create_subscription(
        JointState, "encoder",
        lambda m: late.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec), qos)
    probe.spin_until(lambda: sum(stamp < created for stamp in late) >= 150, 30.0,
                     "the writer's history at the late reader")
    assert late == sorted(late)  # the history first, in order, then the live samples
