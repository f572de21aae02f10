"""One master per axis, over DDS in process (:mod:`loop_harness`): a simulator commanded by
two publishers on ``iq_command`` latches FAULT_MULTIPLE_MASTERS, reports it on
``motor_state.fault_bits`` and as an ERROR on ``/diagnostics``, and commands 0 A: the two
masters' opposite currents no longer move the rotor. (The rule itself is the pure
strategies', ``test_sim_strategies``.)"""

from __future__ import annotations

import pytest

from ptos_sim.stepping import FAULT_MULTIPLE_MASTERS

pytestmark = pytest.mark.ros

WAIT = 30.0  # s: bound of each wait


def test_two_commanders_latch_the_simulator_at_0_A(loop) -> None:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from ptos_msgs.msg import CurrentCommand, MotorState

    assert MotorState.FAULT_MULTIPLE_MASTERS == FAULT_MULTIPLE_MASTERS
    loop.simulator("plant:=double_integrator", "motor_state_rate:=500.0", "command_timeout:=1.0")
    probe = loop.probe
    statuses: list = []
    probe.node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: statuses.extend(s for s in m.status if "motor simulator" in s.name), 50)
    first = probe.node.create_publisher(CurrentCommand, "iq_command", 10)
    probe.spin_until(lambda: first.get_subscription_count() > 0 and len(probe.motor) > 0, WAIT,
                     "the simulator")

    def command(publisher, iq: float) -> None:
        publisher.publish(CurrentCommand(iq=iq))

    # one master: its current moves the rotor
    n = len(probe.motor)
    probe.spin_until(lambda: (command(first, 0.5), any(
        m.iq_ref == 0.5 and abs(m.speed) > 0.0 for _, m in probe.motor[n:]))[1], WAIT,
        "the rotor moving under the first master")
    assert all(m.fault_bits == 0 for _, m in probe.motor)
    # a second one: latched, 0 A whatever either sends
    second = probe.node.create_publisher(CurrentCommand, "iq_command", 10)
    probe.spin_until(lambda: (command(first, 0.5), command(second, -0.5), any(
        m.fault_bits & FAULT_MULTIPLE_MASTERS for _, m in probe.motor))[2], WAIT,
        "FAULT_MULTIPLE_MASTERS on motor_state")
    n = len(probe.motor)
    probe.spin_until(lambda: (command(first, 0.5), command(second, -0.5),
                              len(probe.motor) > n + 20)[2], WAIT, "motor states after it")
    after = [m for _, m in probe.motor[n:]]
    assert all(m.fault_bits == FAULT_MULTIPLE_MASTERS and m.iq_ref == 0.0 for m in after)
    assert after[-1].speed == pytest.approx(after[0].speed, abs=1e-9)  # no current acts
    status = None

    def error_seen() -> bool:
        nonlocal status
        status = next((s for s in statuses if s.level == DiagnosticStatus.ERROR), None)
        return status is not None

    probe.spin_until(error_seen, WAIT, "an ERROR on /diagnostics")
    assert "more than one publisher on iq_command" in status.message, status.message
    # the second master gone: still latched
    probe.node.destroy_publisher(second)
    n = len(probe.motor)
    probe.spin_until(lambda: (command(first, 0.5), len(probe.motor) > n + 20)[1], WAIT,
                     "motor states with one master again")
    assert all(m.fault_bits == FAULT_MULTIPLE_MASTERS and m.iq_ref == 0.0
               for _, m in probe.motor[n:])
    probe.node.destroy_publisher(first)
