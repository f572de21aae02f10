"""The drive node's wiring over DDS: the watchdog's state without an encoder, the encoder
publishers' matched count, the quick stop of SIGINT (nodes in process: controller,
simulator and probe on one rclpy context, :mod:`loop_harness`); a set-point flood (the
controller, simulator and flooder as processes: the controller's own delay is judged).

The drive's rules themselves (faults, reset, stall, quick stop) are the pure
``test_drive_loop``'s. Truth from ``motor_state`` (the double integrator reports the
applied i_q* and the true speed exactly); every wait is on a message seen, bounded.
"""

from __future__ import annotations

import math
import sys
import time

import pytest
from ros_probe import (LOCKSTEP_ANSWER_TIMEOUT, LOCKSTEP_IDLE_TIMEOUT, SLACK, probe,  # noqa: F401 (fixture)
                       ptos_node_argv, set_lockstep_timeout)

from ptos_servo.core.modes import Mode

pytestmark = pytest.mark.ros

FAULT, HOLD, QUICK_STOP, DISABLED = Mode.FAULT, Mode.HOLD, Mode.QUICK_STOP, Mode.DISABLED
DI = ("plant:=double_integrator", "motor_state_rate:=500.0")


def test_no_encoder_from_the_start_is_a_visible_fault_without_commands(loop) -> None:
    from ptos_servo.supervision import FAULT_NO_ENCODER

    probe = loop.probe
    loop.controller()
    probe.wait_matched("iq_command")  # so that no command received means none was sent
    n = len(probe.states)
    probe.spin_until(lambda: len(probe.states) > n + 50, 30.0, "controller_state without an encoder")
    assert {(m.mode, m.fault_bits, m.u_applied) for _, m in probe.states} == {(FAULT, FAULT_NO_ENCODER, 0.0)}
    assert probe.commands == []  # a motor never commanded keeps its holding brake
    [result] = probe.set_parameters("controller", zeta=0.7)  # the node is alive and serving
    assert result.successful
    response = probe.reset_fault()
    assert not response.success and "no encoder sample since start" in response.message


@pytest.mark.realtime
def test_a_second_publisher_on_encoder_latches_until_it_is_gone(loop) -> None:
    """The encoder reader's matched count over DDS (the pure rule: test_drive_loop's
    second source): a second writer faults the loop, 0 A, reset refused until it is gone."""
    from ptos_servo.supervision import FAULT_MULTIPLE_SOURCES

    probe = loop.probe
    loop.controller(*SLACK)
    loop.simulator(*DI)
    probe.wait_holding()
    assert probe.encoder_pub is not None  # a second source appears (it need not even publish)
    n = len(probe.states)
    probe.spin_until(lambda: any(m.fault_bits & FAULT_MULTIPLE_SOURCES for _, m in probe.states[n:]),
                     30.0, "the multiple-sources fault")
    faulted = next(i for i in range(n, len(probe.states)) if probe.states[i][1].mode == FAULT)
    probe.spin_for(0.1)
    assert all(m.mode == FAULT and m.u_applied == 0.0 for _, m in probe.states[faulted:])
    response = probe.reset_fault()
    assert not response.success and "more than one publisher" in response.message
    probe.drop_encoder_pub()
    response = probe.reset_until_accepted()  # once the controller saw the publisher go
    assert response.success, response.message
    probe.wait_holding(len(probe.states))


def test_quick_stop_on_sigint_brakes_to_rest_before_0_A(loop, capfd) -> None:
    """Lockstep, Ctrl-C at 150 rad/s (v_max): the rotor comes to rest under control, then 0 A
    (the node's controlled stop of :func:`~ptos_servo.nodes.runtime.spin_node`)."""
    probe = loop.probe
    # v_max = 150 rad/s and a target 900 rad away: 6 s of simulated cruising to stop in
    controller = loop.controller("use_sim_time:=true", "v_max:=150.0")
    # every sample is answered until the controller has stopped: each answer is waited for
    # (a late one on a loaded machine is no 0 A step); then the short timeout lets the
    # simulator step on at 0 A without a controller
    loop.simulator(*DI, "mode:=lockstep",
                   f"lockstep_timeout:={LOCKSTEP_ANSWER_TIMEOUT}")
    probe.wait_holding()
    probe.publish_setpoint(900.0)
    probe.wait_speed(140.0, 30.0)
    stopped_at = len(probe.motor)
    controller.interrupt()
    set_lockstep_timeout(probe, LOCKSTEP_IDLE_TIMEOUT)

    def trailing_zero() -> int:
        """Index (in motor_state from the stop on) where the final run of i_q = 0 starts."""
        after = probe.motor[stopped_at:]
        i = len(after)
        while i > 0 and after[i - 1][1].iq == 0.0:
            i -= 1
        return i

    # the simulator steps on with 0 A once nobody commands (lockstep_timeout)
    probe.spin_until(lambda: len(probe.motor) - stopped_at - trailing_zero() >= 5, 30.0,
                     "motor_state at 0 A after the stop")
    after = [m for _, m in probe.motor[stopped_at:]]
    zero = trailing_zero()
    v0 = max(m.speed for m in after)
    # the rotor was braked (at up to u_max) to rest before the current went to 0 A
    assert v0 > 140.0 and zero > 0 and abs(after[zero].speed) < 2.0, (v0, after[zero].speed)
    assert all(abs(m.speed) < 2.0 for m in after[zero:])
    assert min(m.iq for m in after[:zero]) < -1.0  # it braked
    braking = sum(m.mode == QUICK_STOP for _, m in probe.states) * 0.002
    # the PTOS braking curve at alpha u_max, the settling in its linear zone, REST_SAMPLES
    assert 0.0 < braking < v0 / (1120.0 * 1.5 * 0.95) + 0.15, braking
    assert probe.commands[-1][1].iq == 0.0
    log = capfd.readouterr().err
    assert "quick stop done (at rest): 0 A" in log, log[-3000:]


FLOOD = """
import os, sys, time, rclpy
from std_msgs.msg import Float64
rclpy.init()
node = rclpy.create_node("flood")
pub = node.create_publisher(Float64, "setpoint", 10)
msg = Float64(data=2.0)
while not os.path.exists(sys.argv[1]):  # until the controller has taken one of ours
    pub.publish(msg)
    time.sleep(0.01)
print(f"flooding from {time.time_ns()}", flush=True)
n, start = 0, time.monotonic()
while n < 10_000:  # at most 10,000 a second: as fast as this machine makes them
    while n < min(10_000, (time.monotonic() - start) * 10_000):
        msg.data = 1.0 + 1e-4 * (n % 100)
        pub.publish(msg)
        n += 1
    time.sleep(0.001)  # pacing the next millisecond's 10 (not a busy loop: a CPU hog of its own)
print(f"flooded until {time.time_ns()}", flush=True)
print(f"sent {n} in {time.monotonic() - start:.2f} s", flush=True)
"""


def test_a_setpoint_flood_does_not_disturb_the_loop(processes, probe, tmp_path) -> None:
    """10,000 set-points at up to 10,000/s (as fast as the sender makes them here), lockstep
    (a stall of this loaded machine cannot raise an encoder timeout; the simulator waits for
    every answer): every encoder sample from the flood on is answered within lockstep_timeout
    (2 s: this loaded machine stalls a process for 0.5 s now and then, flood or not; a sample
    not answered in 2 s is lost, not late), nothing faults, the controller's own
    delay -- the command's source timestamp minus that of the sample it answers: the
    delivery to the controller and its step, not the probe's lag (arrival times at the
    probe were off by up to seconds, either way, when it fell behind) -- stays under 3 T
    (median over the samples the simulator published while the flooder sent; p99 and max
    printed, with the same figures of a quiet second before), the log holds a line a
    second, not one per set-point."""
    import numpy as np

    controller = processes.start("controller", ptos_node_argv("controller", "use_sim_time:=true"))
    simulator = processes.start("simulator", ptos_node_argv(
        "simulator", *DI, "mode:=lockstep", "lockstep_timeout:=2.0"))
    probe.wait_holding()

    def key(m):
        return m.header.stamp.sec, m.header.stamp.nanosec

    def drained(last: tuple[int, int]) -> bool:
        """The probe has the commands up to the one answering the sample stamped ``last``
        (commands arrive in order; one the probe lost does not hold this up)."""
        return bool(probe.commands) and key(probe.commands[-1][1]) >= last

    def delays(samples: set) -> np.ndarray:
        """Per sample (a stamp in ``samples``) the probe saw with its answer: the answer's
        source timestamp - the sample's [s] (both writers on this machine's clock: the
        delivery to the controller and its own delay, not the probe's; a probe on this
        loaded machine may miss messages itself; that every sample was answered is the
        simulator's word: no lockstep timeout in its log)."""
        answered = {key(m): ns for (_, m), ns in zip(probe.commands, probe.source_ns["iq_command"])}
        sent = [(ns, key(m)) for (_, m), ns in zip(probe.encoders, probe.source_ns["encoder"])
                if key(m) in samples and key(m) in answered]
        assert len(sent) > 20, (len(sent), len(samples))
        return np.array([(answered[k] - ns) * 1e-9 for ns, k in sent])

    # a quiet second: the next 500 samples the probe sees, with their answers
    n_enc = len(probe.encoders)
    probe.spin_until(lambda: len(probe.encoders) >= n_enc + 500, 30.0, "a quiet second of samples")
    quiet_samples = {key(m) for _, m in probe.encoders[n_enc:n_enc + 500]}
    probe.spin_until(lambda: drained(max(quiet_samples)), 30.0, "the answers of the quiet second")
    quiet = delays(quiet_samples)
    go = tmp_path / "go"
    flood = processes.start("flood", [sys.executable, "-c", FLOOD, str(go)])
    probe.spin_until(lambda: probe.states[-1][1].setpoint == 2.0, 60.0, "the flooder's first set-point")
    n_states = len(probe.states)
    flood_start = time.time()  # the simulator's log is stamped on the system clock
    go.touch()
    probe.spin_until(lambda: flood.popen.poll() is not None, 60.0, "the flood to end")
    # the flood took: the controller ends with its last set-point
    final = 1.0 + 1e-4 * (9_999 % 100)
    probe.spin_until(lambda: len(probe.states) > n_states + 50
                     and all(m.setpoint == final for _, m in probe.states[-50:]), 60.0,
                     "50 samples after the flood")
    # the flooded samples: those the simulator published while the flooder sent (source
    # timestamps, both on this machine's system clock), whatever the probe noticed of the
    # flood's start and end and whichever states it lost while the machine was busy
    flood_log = flood.log_path.read_text()
    flood_ns = (int(flood_log.split("flooding from ")[1].split()[0]),
                int(flood_log.split("flooded until ")[1].split()[0]))
    flooded_samples = {key(m) for (_, m), ns in zip(probe.encoders, probe.source_ns["encoder"])
                       if flood_ns[0] <= ns <= flood_ns[1]}
    assert flooded_samples, ("no sample seen during the flood", flood_ns)
    probe.spin_until(lambda: drained(max(flooded_samples)), 30.0, "the answers of the flooded samples")
    sent = flood.log_path.read_text().split("sent ")[1].strip()
    flooded = delays(flooded_samples)
    print(f"flood: {sent} set-points; controller delay p50/p99/max: quiet "
          f"{np.percentile(quiet, 50) * 1e3:.2f}/{np.percentile(quiet, 99) * 1e3:.2f}/{quiet.max() * 1e3:.2f} ms "
          f"({quiet.size}), flooded {np.percentile(flooded, 50) * 1e3:.2f}/{np.percentile(flooded, 99) * 1e3:.2f}/"
          f"{flooded.max() * 1e3:.2f} ms ({flooded.size})")
    # the median: on this loaded 2-core machine the tail exceeds 3 T without any flood too
    # (a quiet p99 of 20 ms was seen); with a callback per set-point the median was 5 ms
    assert np.percentile(flooded, 50) <= 3 * 0.002, np.sort(flooded)[-10:]
    assert all(m.mode != FAULT for _, m in probe.states[-200:])
    # every sample answered from the flood on (a sample published before the controller's
    # reader matched the simulator's writer, at the start of the run, is not this test's)
    late = [line for line in simulator.log_path.read_text().splitlines()
            if "no command answered" in line and float(line.split("[")[2].split("]")[0]) >= flood_start]
    assert not late, late
    processes.stop(controller)
    log = controller.log_path.read_text()
    targets = log.count("] [controller]: target ")
    stamp = probe.states[-1][1].header.stamp
    simulated = stamp.sec + stamp.nanosec * 1e-9  # log_interval runs on the node clock
    # 10,000 set-points (and the flooder's first ones), a burst of 5 lines per log_interval
    assert 1 <= targets <= 5 * (math.ceil(simulated) + 1), (targets, simulated)
