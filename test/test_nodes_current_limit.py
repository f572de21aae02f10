"""The simulator node as a drive over DDS: i_q* clamped to current_limit, non-finite commands
ignored, one log line per burst; the truth read from ``motor_state``.

Both plants in lockstep, the test answering every encoder sample as a controller would (so
what the plant was given is known sample by sample, whatever the machine's load: the
realtime PMSM needs more CPU than real time on a loaded 2-core machine and falls behind),
and the realtime node path with the double integrator. The simulator node runs in process
(:mod:`loop_harness`), its log read from this process's stderr.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import pytest
from ros_probe import LOCKSTEP_ANSWER_TIMEOUT
from test_sim_command import LIMIT, PMSM_OVERSHOOT

from ptos_sim.command import BURST_QUIET

pytestmark = pytest.mark.ros

T_NS = 2_000_000  # the period [ns]
#: command_timeout [s] of the lockstep run: 10.5 periods, so the last valid reference is
#: held over exactly 10 refused answers (no sample on the boundary).
LOCKSTEP_COMMAND_TIMEOUT = 0.021
#: Phases of the lockstep run, by sample k: i_q* answered.
PHASES = ((50, 1e9), (100, -1e9), (110, 0.5), (140, math.nan))
NON_FINITE = (math.nan, math.inf, -math.inf)


class DriveProbe:
    """The test's side of the loop: publishes iq_command, records motor_state; in lockstep
    it answers each encoder sample with the command ``script(k)`` stamped like the sample."""

    def __init__(self, context, script: Callable[[int], float] | None = None) -> None:
        import rclpy
        from ptos_msgs.msg import CurrentCommand, MotorState
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState

        self.node = rclpy.create_node("drive_probe", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.motor: list = []
        self.node.create_subscription(MotorState, "motor_state", self.motor.append, 1000)
        self.commands = self.node.create_publisher(CurrentCommand, "iq_command", 10)
        self._command = CurrentCommand
        self.script = script
        self.answered: list[tuple[int, float]] = []  # (k, i_q*) sent
        self._pending = None  # a sample received before our writer matched the simulator
        if script is not None:
            self.node.create_subscription(JointState, "encoder", self._on_encoder, 10)

    def _on_encoder(self, msg) -> None:
        self._pending = msg.header.stamp
        self._answer()

    def _answer(self) -> None:
        if self._pending is None or self.commands.get_subscription_count() == 0:
            return
        stamp, self._pending = self._pending, None
        k = (stamp.sec * 1_000_000_000 + stamp.nanosec) // T_NS
        command = self._command(iq=self.script(k))
        command.header.stamp = stamp
        self.commands.publish(command)
        self.answered.append((k, command.iq))

    def spin_until(self, condition: Callable[[], bool], timeout: float,
                   what: Callable[[], str]) -> None:
        """Spin until ``condition()``; ``what()`` names it in the error at the deadline."""
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what()}"
            self.executor.spin_once(timeout_sec=0.005)
            self._answer()

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        self.spin_until(lambda: time.monotonic() >= end, seconds + 1.0, lambda: "the time")

    def counts(self) -> tuple[int, int]:
        """(commands_clamped, commands_rejected) of the latest motor_state."""
        return (self.motor[-1].commands_clamped, self.motor[-1].commands_rejected) if self.motor else (0, 0)

    def connect(self, timeout: float = 30.0) -> None:
        """Realtime: publish a harmless valid command (1 mA; it releases the holding brake)
        until motor_state shows it applied. (Our writer seeing the simulator's reader does
        not mean that reader already accepts our samples: one sent before both sides
        matched is lost.)"""
        deadline = time.monotonic() + timeout
        while not (self.motor and self.motor[-1].iq_ref == 0.001):
            assert time.monotonic() < deadline, "the simulator never applied a command"
            self.commands.publish(self._command(iq=0.001))
            self.spin_for(0.02)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


def log_lines(capfd) -> tuple[list[str], list[str]]:
    """The simulator's clamp lines and refusal lines."""
    log = [line for line in capfd.readouterr().err.splitlines() if "[simulator]" in line]
    return ([line for line in log if "exceeds current_limit" in line],
            [line for line in log if "is not finite" in line])


@pytest.mark.parametrize("plant", ["pmsm", "double_integrator"])
def test_lockstep_clamps_1e9_A_and_ignores_nan(loop, capfd, plant) -> None:
    quiet_from: list[float] = []  # wall time at which the quiet phase began

    def script(k: int) -> float:
        for end, iq in PHASES:
            if k < end:
                return NON_FINITE[k % 3] if math.isnan(iq) else iq
        # quiet (0 A) for BURST_QUIET + 0.3 s of wall time, then a second burst of 10
        if not quiet_from:
            quiet_from.append(time.monotonic())
        quiet = time.monotonic() - quiet_from[0] < BURST_QUIET + 0.3
        burst = sum(1 for _, iq in probe.answered if iq == 1e9) - 50
        return 0.0 if quiet or burst >= 10 else 1e9

    probe = DriveProbe(loop.context, script)
    try:
        # every answer waited for (LOCKSTEP_ANSWER_TIMEOUT): one late on a loaded machine
        # would be a 0 A step and the scripted counts one short
        sim = loop.simulator(f"plant:={plant}", "mode:=lockstep", f"lockstep_timeout:={LOCKSTEP_ANSWER_TIMEOUT}",
                             "motor_state_rate:=500.0", f"command_timeout:={LOCKSTEP_COMMAND_TIMEOUT}")
        probe.spin_until(lambda: probe.counts() == (110, 30), 120.0,
                         lambda: f"110 clamped and 30 refused commands (at {probe.counts()})")
        sim.interrupt()
    finally:
        probe.close()
    # motor_state at sample k + 1 shows the reference applied over [t_k, t_k+1]
    by_k = {(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec) // T_NS - 1: m
            for m in probe.motor}
    assert all(k in by_k for k in range(140)), "a motor_state of the scripted part is missing"
    tolerance = LIMIT * PMSM_OVERSHOOT if plant == "pmsm" else 0.0  # the DI applies i_q* itself
    assert [by_k[k].iq_ref for k in range(100)] == [LIMIT] * 50 + [-LIMIT] * 50
    assert all(abs(m.iq) <= LIMIT + tolerance for m in probe.motor), "never above the limit"
    assert max(abs(by_k[k].iq) for k in range(100)) >= 0.5 * LIMIT  # the current did flow
    if plant == "double_integrator":
        assert [by_k[k].iq for k in range(100)] == [LIMIT] * 50 + [-LIMIT] * 50
    # refused: the last valid 0.5 A stays for command_timeout (10 answers), then 0 A
    assert [by_k[k].iq_ref for k in range(110, 140)] == [0.5] * 10 + [0.0] * 20
    assert [by_k[k].commands_rejected for k in range(109, 140)] == list(range(31))
    fields = ("angle", "speed", "iq", "id", "uq", "ud", "disturbance", "iq_ref")
    assert all(math.isfinite(getattr(m, f)) for m in probe.motor for f in fields)
    clamp_lines, refusal_lines = log_lines(capfd)
    assert len(clamp_lines) == 2, clamp_lines  # one per burst: 100 commands, then 10
    assert "clamped to +2.7 A" in clamp_lines[0] and "99 more" in clamp_lines[1]
    assert len(refusal_lines) == 1, refusal_lines


@pytest.mark.realtime
def test_realtime_clamps_and_ignores_nan(loop, capfd) -> None:
    """The realtime node path, double integrator (its motor_state iq is the applied i_q*)."""
    probe = DriveProbe(loop.context)
    try:
        sim = loop.simulator("plant:=double_integrator", "motor_state_rate:=500.0",
                             "command_timeout:=5.0")  # longer than any stall of a loaded machine

        def send(values: list[float], counts: tuple[int, int]) -> None:
            for iq in values:  # at most 5 at once: the simulator's subscription keeps 10
                probe.commands.publish(probe._command(iq=iq))
            probe.spin_until(lambda: probe.counts() == counts, 10.0,
                             lambda: f"the counts {counts} (at {probe.counts()})")

        probe.connect()
        start = len(probe.motor)
        send([1e9] * 5, (5, 0))
        probe.spin_for(0.02)
        clamped = probe.motor[start:]
        assert {m.iq_ref for m in clamped if m.commands_clamped} == {LIMIT}
        assert max(m.iq for m in clamped) == LIMIT
        send([-0.5], (5, 0))
        probe.spin_until(lambda: probe.motor[-1].iq_ref == -0.5, 10.0, lambda: "i_q* = -0.5 A")
        start = len(probe.motor)
        send(list(NON_FINITE) + [math.nan], (5, 4))
        probe.spin_for(0.02)
        assert {m.iq_ref for m in probe.motor[start:]} == {-0.5}
        assert all(math.isfinite(m.speed) and abs(m.iq) <= LIMIT for m in probe.motor)
        sim.interrupt()
    finally:
        probe.close()
    clamp_lines, refusal_lines = log_lines(capfd)
    assert len(clamp_lines) == 1 and len(refusal_lines) == 1, (clamp_lines, refusal_lines)
