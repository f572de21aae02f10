"""The managed (lifecycle) controller over DDS: controller, simulator and probe nodes in
process (:mod:`loop_harness`); ``ptos lifecycle`` called in process; truth from ``motor_state`` (the double integrator reports the applied i_q* and
the true speed exactly). Lockstep where numbers are judged; every wait is on an event,
bounded.
"""

from __future__ import annotations

import pytest
from ros_probe import MANAGED_LOCKSTEP, SLACK, expect_answers

from ptos_servo.core.modes import Mode

pytestmark = pytest.mark.ros

FAULT, HOLD, QUICK_STOP, DISABLED = Mode.FAULT, Mode.HOLD, Mode.QUICK_STOP, Mode.DISABLED
DI = ("plant:=double_integrator", "motor_state_rate:=500.0")
B, U_MAX = 1120.0, 1.5  # the double integrator's gain [rad/s^2/A] and the paper's u_max [A]


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _states_since(probe, n: int) -> list:
    return [m for _, m in probe.states[n:]]


def test_managed_lockstep_no_torque_until_active_hold_and_deactivate_is_a_quick_stop(
        loop, capfd) -> None:
    probe = loop.probe
    loop.controller("use_sim_time:=true", "autostart:=false", "v_max:=150.0")
    # unanswered samples step on at 0 A after the short lockstep_timeout (no answer: no
    # hang); from the first activation on every sample is answered and waited for
    loop.simulator(*DI, *MANAGED_LOCKSTEP)
    probe.wait_matched("iq_command")  # so that no command received means none was sent
    n = len(probe.states)
    probe.spin_until(lambda: len(probe.states) > n + 20, 60.0, "controller_state while unconfigured")
    assert probe.lifecycle_state() == "unconfigured"
    # reported, disabled, and not a single command: the motor gets no torque
    assert {(m.mode, m.u_applied) for m in _states_since(probe, 0)} == {(DISABLED, 0.0)}
    assert probe.change_state("configure") and probe.lifecycle_state() == "inactive"
    n = len(probe.states)
    probe.spin_until(lambda: len(probe.states) > n + 20 and len(probe.motor) > 20, 60.0,
                     "controller_state and motor_state while inactive")
    assert {(m.mode, m.u_applied) for m in _states_since(probe, 0)} == {(DISABLED, 0.0)}
    assert probe.commands == []
    assert probe.motor and {(m.iq_ref, m.speed) for _, m in probe.motor} == {(0.0, 0.0)}

    # activate: servo on, holding where the axis is (nothing moves without a set-point)
    assert probe.change_state("activate") and probe.lifecycle_state() == "active"
    expect_answers(probe)
    n = len(probe.states)
    probe.wait_holding(n)
    held = _states_since(probe, n)
    assert {m.setpoint for m in held if m.mode == HOLD} == {0.0}
    assert max(abs(m.angle) for _, m in probe.motor) < 1e-9

    # deactivate mid-move at 150 rad/s: brake to rest under control, then 0 A
    probe.publish_setpoint(900.0)
    probe.wait_speed(140.0, 60.0)
    stopped_at = len(probe.motor)
    assert probe.change_state("deactivate")  # the response comes once the axis is at rest
    assert probe.lifecycle_state() == "inactive"
    probe.spin_until(lambda: len(probe.motor) > stopped_at + 50
                     and probe.motor[-1][1].iq_ref == 0.0, 30.0, "motor_state at 0 A")
    after = [m for _, m in probe.motor[stopped_at:]]
    zero = next(i for i, m in enumerate(after) if m.iq_ref == 0.0 and abs(m.speed) < 2.0
                and all(x.iq_ref == 0.0 for x in after[i:]))
    v0 = max(m.speed for m in after)
    assert v0 > 140.0 and min(m.iq_ref for m in after[:zero]) < -1.0  # it braked
    assert all(abs(m.speed) < 2.0 for m in after[zero:]), [m.speed for m in after[zero:zero + 10]]
    # from the first braking sample (when the transition's request arrived depends on the
    # wall clock: the axis cruises until then) to rest at 0 A, on the simulator's stamps
    brake = next(i for i, m in enumerate(after) if m.iq_ref < -1.0)
    braking = _seconds(after[zero].header.stamp) - _seconds(after[brake].header.stamp)
    # the PTOS braking at alpha u_max from v0 (alpha = 0.95), its linear zone, rest samples
    assert 0.0 < braking < v0 / (B * U_MAX * 0.95) + 0.2, braking
    log = capfd.readouterr().err
    assert "quick stop done (at rest): 0 A" in log and "lifecycle: quick stop done, 0 A -> inactive" in log

    # inactive after servo-on: explicit 0 A answers, mode DISABLED; a set-point moves nothing
    n, c = len(probe.states), len(probe.commands)
    probe.publish_setpoint(-50.0)
    # the commands answering the samples from then on, by their stamps (each topic has its
    # own reader: under make test-stress the probe had 100 more states and no command yet)
    since = _seconds(probe.states[n - 1][1].header.stamp)

    def answers() -> list[float]:
        return [m.iq for _, m in probe.commands[c:] if _seconds(m.header.stamp) > since]

    probe.spin_until(lambda: len(probe.states) > n + 100 and len(answers()) > 20, 30.0,
                     "controller_state and iq_command while inactive")
    assert {(m.mode, m.u_applied) for m in _states_since(probe, n + 1)} == {(DISABLED, 0.0)}
    assert set(answers()) == {0.0}
    rest = probe.motor[-1][1]

    # activate again: holds the present position (that of its first sample), not the old
    # target nor the ignored one; the axis stays there. Meanwhile the frictionless rotor at
    # 0 A drifts on at its residual speed (below standstill_speed), for as long as the
    # activation takes on simulated time: the held position is where that drift took it
    n = len(probe.states)
    assert probe.change_state("activate")
    probe.wait_holding(n)
    hold = [m for m in _states_since(probe, n) if m.mode == HOLD]
    drifted = rest.angle + rest.speed * (_seconds(hold[0].header.stamp) - _seconds(rest.header.stamp))
    assert hold[0].setpoint == hold[0].position and abs(hold[0].setpoint - drifted) < 0.01, \
        (hold[0].setpoint, rest.angle, rest.speed)
    assert {m.setpoint for m in hold} == {hold[0].setpoint}
    m = len(probe.motor)
    probe.spin_until(lambda: len(probe.motor) > m + 100, 30.0, "motor_state while holding")
    assert all(abs(x.angle - hold[0].setpoint) < 0.01 for _, x in probe.motor[m:])
    assert abs(probe.motor[-1][1].speed) < 0.1

    # cleanup and shutdown: 0 A, the state reported; finalized
    assert probe.change_state("deactivate") and probe.change_state("cleanup")
    assert probe.lifecycle_state() == "unconfigured"
    n = len(probe.states)
    probe.spin_until(lambda: len(probe.states) > n + 20, 30.0, "controller_state unconfigured")
    assert {(m.mode, m.u_applied) for m in _states_since(probe, n)} == {(DISABLED, 0.0)}
    assert probe.change_state("shutdown") and probe.lifecycle_state() == "finalized"
    assert probe.commands[-1][1].iq == 0.0


@pytest.mark.realtime
def test_realtime_loaded_axis_is_braked_until_activate_then_held_where_it_is(loop) -> None:
    """Realtime, T_L = 0.1 N m: no command before the servo is on, so the simulator's holding
    brake keeps the rotor at 0 while unconfigured and inactive (a 0 A command would release
    it and the load would turn the axis); activated, it holds the position it had. (The
    excursion is judged in lockstep below: a realtime loop of Python processes on this
    loaded machine rings under load whether started managed or not.)"""
    probe = loop.probe
    loop.controller("autostart:=false", *SLACK)
    loop.simulator(*DI, "load_torque:=0.1")
    probe.spin_until(lambda: len(probe.states) > 100, 60.0, "controller_state while unconfigured")
    assert probe.change_state("configure")
    n, k = len(probe.states), len(probe.motor)
    # the simulator's motor_state too (its writer may reach the probe later than the
    # controller's, a matter of discovery on a loaded machine)
    probe.spin_until(lambda: len(probe.states) > n + 100 and len(probe.motor) > k + 100, 60.0,
                     "controller_state and motor_state while inactive")
    assert probe.commands == [] and {m.mode for m in _states_since(probe, 0)} == {DISABLED}
    assert {(m.angle, m.speed) for _, m in probe.motor} == {(0.0, 0.0)}  # the brake holds
    assert probe.change_state("activate")
    n = len(probe.states)
    probe.wait_holding(n)
    held = [x for x in _states_since(probe, n) if x.mode == HOLD]
    assert {x.setpoint for x in held} == {0.0}  # where the brake held it


def test_lockstep_activation_catches_a_falling_loaded_axis_and_holds_it(loop) -> None:
    """Lockstep (no brake in the model), T_L = 0.1 N m: inactive, the axis falls at 0 A;
    activated, it is braked within the braking distance of its speed and held at the
    position of the activation's first sample (the same as the pure loop test)."""
    load = 0.1 / 0.712  # [A]
    probe = loop.probe
    loop.controller("use_sim_time:=true", "autostart:=false")
    loop.simulator(*DI, *MANAGED_LOCKSTEP, "load_torque:=0.1")
    assert probe.change_state("configure")
    probe.spin_until(lambda: probe.motor and probe.motor[-1][1].angle < -1.0, 60.0, "the axis falling")
    assert probe.commands == [] and {m.iq_ref for _, m in probe.motor} == {0.0}
    n, m = len(probe.states), len(probe.motor)
    assert probe.change_state("activate")
    expect_answers(probe)
    probe.wait_holding(n)
    hold = [x for x in _states_since(probe, n) if x.mode == HOLD]
    target = hold[0].setpoint
    k = len(probe.motor)
    probe.spin_until(lambda: len(probe.motor) > k + 250, 30.0, "0.5 s of simulated holding")
    after = [x for _, x in probe.motor[m:]]
    # the speed when the servo came on, and the braking distance from it at alpha u_max - load;
    # the law starts from e = 0 (not on its braking curve) and answers a sample late: a
    # bound of twice that distance and two samples at speed (seen: 1.9 times, -15.8 rad/s)
    start = next(i for i, x in enumerate(after) if x.iq_ref != 0.0)
    v = after[start].speed
    reach = v * v / (2 * B * (0.95 * U_MAX - load))
    overshoot = target - min(x.angle for x in after)
    assert v < -5.0 and overshoot < 2 * reach + 2 * abs(v) * 0.002 + 0.02, (v, overshoot, reach)
    assert all(abs(x.angle - target) < 1e-3 for x in after[-100:]), (target, after[-1].angle)
    assert abs(after[-1].speed) < 0.05


def test_configure_with_an_invalid_parameter_fails_and_stays_unconfigured(loop, capfd) -> None:
    # each value within its range, the combination not: omega_o <= 2 pi / (10 T) = 314 rad/s
    probe = loop.probe
    loop.controller("autostart:=false", "omega_o:=1000.0")
    assert probe.lifecycle_state() == "unconfigured"
    assert not probe.change_state("configure")
    assert probe.lifecycle_state() == "unconfigured"
    # the line is written before the transition's response is sent
    line = next(x for x in capfd.readouterr().err.splitlines() if "configure failed" in x)
    assert "omega_o" in line and "staying unconfigured" in line, line
    [result] = probe.set_parameters("controller", omega_o=200.0)
    assert result.successful, result.reason
    assert probe.change_state("configure") and probe.lifecycle_state() == "inactive"


@pytest.mark.realtime
def test_autostart_default_is_active_and_the_lifecycle_services_exist(loop) -> None:
    probe = loop.probe
    loop.controller(*SLACK)
    loop.simulator(*DI)
    assert probe.lifecycle_state() == "active"
    probe.wait_holding()
    services = dict(probe.node.get_service_names_and_types())
    for name in ("change_state", "get_state", "get_available_states",
                 "get_available_transitions", "get_transition_graph", "reset_fault"):
        assert f"/controller/{name}" in services, sorted(services)


def test_deferred_parameters_are_validated_at_validate(ros_context) -> None:
    """A managed node accepts invalid start-up values and validates them at configure."""
    import rclpy
    from rclpy.parameter import Parameter

    from ptos_servo.errors import ParameterError
    from ptos_servo.nodes.parameters import DataclassParameters
    from ptos_servo.supervision import SupervisionParams

    node = rclpy.create_node("deferred", context=ros_context, parameter_overrides=[
        Parameter("position_min", value=5.0), Parameter("position_max", value=1.0)])
    try:
        with pytest.raises(ParameterError, match="position_min"):
            DataclassParameters(node, SupervisionParams)  # not deferred: refused at once
        other = rclpy.create_node("deferred2", context=ros_context, parameter_overrides=[
            Parameter("position_min", value=5.0), Parameter("position_max", value=1.0)])
        try:
            group = DataclassParameters(other, SupervisionParams, deferred=True)
            for attempt in (lambda: group.value, group.validate):
                with pytest.raises(ParameterError, match="position_min"):
                    attempt()
            [result] = other.set_parameters([Parameter("position_max", value=10.0)])
            assert result.successful, result.reason
            assert group.validate().position_max == 10.0 and group.value.position_min == 5.0
        finally:
            other.destroy_node()
    finally:
        node.destroy_node()


def test_ptos_lifecycle_gets_lists_and_sets_as_ros2_lifecycle(loop, capsys) -> None:
    """``ptos lifecycle`` (in process: its own rclpy context and participant) on an
    in-process controller."""
    from ptos_servo.cli.main import main

    loop.controller("autostart:=false")

    def ptos(*words: str) -> tuple[int, str, str]:
        status = main(list(words))
        out, err = capsys.readouterr()
        return status, out, err

    status, out, err = ptos("lifecycle", "get", "/controller")
    assert (status, out.strip()) == (0, "unconfigured"), err
    status, out, _ = ptos("lifecycle", "list", "/controller")
    assert status == 0 and {"configure", "shutdown"} <= set(out.split())
    status, out, _ = ptos("lifecycle", "set", "/controller", "activate")  # not from unconfigured
    assert status == 1 and "activate FAILED in state unconfigured" in out
    status, out, err = ptos("lifecycle", "set", "controller", "configure", "activate")
    assert status == 0, out + err
    assert [x for x in out.splitlines() if x.startswith("/controller")] == [
        "/controller: configure: unconfigured -> inactive", "/controller: activate: inactive -> active"]
    status, _, err = ptos("lifecycle", "set", "/controller", "enable")
    assert status == 2 and err.startswith("ptos: error: unknown transition 'enable'")


def test_an_exception_in_a_transition_is_error_processing_back_to_unconfigured(ros_context) -> None:
    """In process: activate raising (its loop gone) is logged, on_error leaves the node
    unconfigured with no loop (0 A), and it can be configured and activated again."""
    from rclpy.lifecycle import TransitionCallbackReturn

    from ptos_servo.drive.lifecycle import Phase
    from ptos_servo.nodes.controller import ControllerNode

    node = ControllerNode(context=ros_context, cli_args=["--ros-args", "-p", "autostart:=false"])
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node._state_machine.current_state[1] == "inactive" and node._loop is not None
        node._loop = None  # activate now raises
        assert node.trigger_activate() == TransitionCallbackReturn.ERROR
        assert node._state_machine.current_state[1] == "unconfigured"
        assert node._gate.phase is Phase.UNCONFIGURED and node._loop is None and not node._gate.drives
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert node._state_machine.current_state[1] == "active" and node._gate.drives
    finally:
        node.destroy_node()
