"""The lifecycle's pure parts: the gate (what each state lets out) and the loop's disabled
state that ``inactive`` keeps it in (no DDS: the loop and a plant in lockstep)."""

from __future__ import annotations

import math

from test_drive_loop import K_T, Rig

from ptos_servo.drive.lifecycle import LifecycleGate, LifecycleParams, Phase, activation_refusal
from ptos_servo.drive.state import MODE_DISABLED, MODE_FAULT, MODE_HOLD, DriveState, LoopOutput
from ptos_servo.supervision import FAULT_ENCODER_NONFINITE
from ptos_servo.validation import field_specs
from ptos_sim.double_integrator import DoubleIntegrator

DRIVING = LoopOutput(1.2, 1.4, 0.5, 30.0, 0.1, 1, 0, 2.0, 1.5, True)


def test_only_active_lets_the_loop_drive() -> None:
    gate = LifecycleGate()
    assert gate.phase is Phase.UNCONFIGURED and not gate.drives and not gate.takes_setpoints
    for phase in (Phase.UNCONFIGURED, Phase.INACTIVE):
        gate.move_to(phase)
        out = gate.gate(DRIVING)
        # never servo-on: no command at all (a holding brake stays on), the state reported
        assert (out.u_applied, out.u_unsaturated, out.mode, out.command) == (0.0, 0.0, MODE_DISABLED, False)
        assert (out.position, out.setpoint, out.v_hat) == (1.5, 2.0, 30.0)
    gate.move_to(Phase.ACTIVE)
    assert gate.drives and gate.takes_setpoints and gate.gate(DRIVING) is DRIVING
    gate.move_to(Phase.INACTIVE)  # after servo-on: an explicit 0 A answers every sample
    out = gate.gate(DRIVING)
    assert (out.u_applied, out.mode, out.command) == (0.0, MODE_DISABLED, True)
    faulted = gate.gate(DRIVING._replace(fault_bits=FAULT_ENCODER_NONFINITE, mode=MODE_FAULT))
    assert (faulted.mode, faulted.fault_bits, faulted.u_applied) == (MODE_FAULT, FAULT_ENCODER_NONFINITE, 0.0)
    silent = DRIVING._replace(command=False)  # a watchdog state stays without a command
    assert gate.gate(silent).command is False
    unconfigured = gate.unconfigured(0.25)
    assert (unconfigured.position, unconfigured.mode, unconfigured.u_applied, unconfigured.command) == (
        0.25, MODE_DISABLED, 0.0, True)
    assert math.isnan(unconfigured.setpoint)
    gate.move_to(Phase.FINALIZED)
    assert not gate.publishes and gate.gate(DRIVING).command is False
    assert gate.unconfigured(0.0).command is False


def test_autostart_is_a_declared_read_only_field_default_true() -> None:
    spec = field_specs(LifecycleParams)["autostart"]
    assert LifecycleParams().autostart is True and spec.read_only and spec.kind == "bool"


def test_activation_is_refused_with_a_latched_fault_only() -> None:
    assert "reset_fault" in activation_refusal(DriveState.FAULT, "encoder timeout")
    assert "encoder timeout" in activation_refusal(DriveState.FAULT, "encoder timeout")
    for state in (DriveState.DISABLED, DriveState.NOT_READY, DriveState.ENABLED):
        assert activation_refusal(state, "none") is None


def _inactive(rig: Rig, gate: LifecycleGate, seconds: float) -> list[LoopOutput]:
    """Samples while not active, as the node runs them: the loop steps and is disabled,
    the gate's output reaches the plant."""
    outs = []
    for _ in range(round(seconds / 0.002)):
        y = rig.plant.encoder_position()
        out = rig.loop.on_sample(y, rig.t, rig.t)
        rig.loop.disable(rig.t)
        out = gate.gate(out)
        rig.outputs.append(out)
        rig.plant.advance(out.u_applied if out.command else 0.0, 0.002)
        rig.k += 1
        outs.append(out)
    return outs


def test_inactive_is_0_A_and_activation_holds_where_a_loaded_axis_is() -> None:
    load = -0.24 / K_T  # a constant load torque, as current [A]
    rig = Rig(DoubleIntegrator(b=1120.0, disturbance=lambda t: load))
    gate = LifecycleGate()
    gate.move_to(Phase.INACTIVE)
    outs = _inactive(rig, gate, 0.1)
    assert {(o.u_applied, o.mode, o.command) for o in outs} == {(0.0, MODE_DISABLED, False)}
    assert rig.loop.state is DriveState.DISABLED and rig.plant.position < -1.0  # the load turned it
    assert rig.loop.setpoint(5.0, rig.t) is None or rig.loop.target != 5.0  # not ENABLED: ignored
    # activate: the node resets the disabled loop; it holds the position of the next sample
    assert rig.loop.reset_fault(rig.t)[0]
    gate.move_to(Phase.ACTIVE)
    held_at = rig.plant.encoder_position()
    speed = rig.plant.speed
    outs = rig.run(0.5)
    assert rig.loop.target == held_at and outs[-1].mode == MODE_HOLD
    # the axis was falling at `speed`: it is caught within the braking distance, then held
    reach = speed ** 2 / (2 * 1120.0 * (1.5 + load))
    assert min(o.position for o in outs) > held_at - 1.5 * abs(reach) - 0.05
    assert abs(rig.plant.position - held_at) < 1e-3 and abs(rig.plant.speed) < 0.05


def test_disable_keeps_a_fault_and_reset_while_disabled_then_holds() -> None:
    rig = Rig()
    rig.run(0.05)
    rig.step(encoder=lambda y: math.nan)
    rig.loop.disable(rig.t)
    assert rig.loop.state is DriveState.FAULT  # a fault is never turned into DISABLED
    rig.run(0.05)
    assert rig.loop.reset_fault(rig.t)[0]
    rig.loop.disable(rig.t)
    assert rig.loop.state is DriveState.DISABLED and rig.loop.stop_done()
    out = rig.step()
    assert (out.mode, out.u_applied) == (MODE_DISABLED, 0.0)
    assert rig.loop.reset_fault(rig.t)[0]
    rig.run(0.1)
    assert rig.outputs[-1].mode == MODE_HOLD and abs(rig.plant.position) < 1e-3
