"""The 500 Hz robust PTOS controller node: wiring of :mod:`ptos_servo.core.controller`.

Topics (relative names): subscribes ``encoder`` (sensor_msgs/JointState, position[0] [rad])
and ``setpoint`` (std_msgs/Float64 [rad]); publishes ``iq_command`` (ptos_msgs/CurrentCommand,
stamped with the encoder sample it answers) and ``controller_state`` (ptos_msgs/ControllerState)
every cycle. Parameters: the fields of :class:`~ptos_servo.core.params.PtosParams` and of
:class:`~ptos_servo.supervision.SupervisionParams` (see :data:`PTOS_SPECS`, :data:`SAFETY_SPECS`).

Trigger (``trigger`` parameter, read-only):

* ``sample`` (default): one control step per encoder sample, as a drive's encoder interrupt.
  The command answers exactly the sample it was computed from, with the least delay (no
  waiting for a timer phase), no sample is used twice or skipped when timer and encoder
  drift apart, and it is what makes lockstep simulation deterministic. A watchdog timer
  only looks for the encoder timeout.
* ``timer``: a 1/T timer on the node clock steps with the latest sample (a controller that
  owns the sampling instant; a late sample is reused, an early one overwritten).

Everything beyond wiring (sample validation, timeouts, set-point limits) is in
:mod:`ptos_servo.supervision`; all times come from the node clock, so ``use_sim_time`` works.
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from ptos_msgs.msg import ControllerState, CurrentCommand
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ptos_servo.core.controller import ControlOutput, Mode, PtosController
from ptos_servo.core.params import PtosParams
from ptos_servo.nodes.parameters import DataclassParameters, Spec
from ptos_servo.nodes.qos import LOOP_DEPTH
from ptos_servo.validation import field_spec
from ptos_servo.supervision import (FAULT_ENCODER_TIMEOUT, FAULT_NONE, EncoderSupervisor,
                                    FaultEdges, SupervisionParams, setpoint_rejection)

PTOS_SPECS: dict[str, Spec] = {
    "b": Spec("plant gain b = k_t / J of (1)", "rad/(s^2 A)", 1.0, 1e6),
    "u_max": Spec("actuator limit u_max of (2): i_q saturation", "A", 0.0, 100.0),
    "zeta": Spec("damping of the PTOS linear zone, (6)", "1", 0.0, 10.0),
    "y_l": Spec("half width of the PTOS linear zone, (4)", "rad", 0.0, 100.0),
    "alpha": Spec("acceleration discount factor of (4), in (0, 1)", "1", 0.0, 1.0),
    "T": Spec("controller sample period T", "s", 1e-5, 1.0, read_only=True),
    "omega_o": Spec("observer pole radius omega_o (Butterworth pair), (23); "
                    "at most 2 pi / (10 T)", "rad/s", 0.0, 1e5),
    "v_max": Spec("speed constraint v_m of (19)-(21); .inf disables speed regulation", "rad/s"),
    "k_p": Spec("speed-regulation gain k_p of (21)", "A s/rad", 0.0, 100.0),
    "observer": Spec("observer discretisation: zoh (exact ZOH model) | paper (10)/(23)"),
    "input_delay": field_spec(PtosParams.__dataclass_fields__["input_delay"]),  # type: ignore[dict-item]
}

SAFETY_SPECS: dict[str, Spec] = {
    "trigger": Spec("sample: one step per encoder sample | timer: own 1/T timer",
                    read_only=True),
    "encoder_timeout": Spec("no encoder sample for longer than this: FAULT, 0 A", "s", 0.0, 10.0),
    "position_min": Spec("lowest accepted set-point", "rad", -1e6, 1e6),
    "position_max": Spec("highest accepted set-point", "rad", -1e6, 1e6),
    "max_speed": Spec("largest speed the motor can reach; a larger encoder jump is a fault",
                      "rad/s", 0.0, 1e5),
    "hold_on_start": Spec("before the first set-point: true = hold the first sample's position, "
                          "false = command 0 A"),
}

_ZERO = ControlOutput(0.0, 0.0, 0.0, 0.0, 0.0, Mode.IDLE)


def _seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class ControllerNode(Node):
    """Robust PTOS position controller (500 Hz by default)."""

    def __init__(self, **kwargs) -> None:
        super().__init__("controller", **kwargs)
        self._ptos = DataclassParameters(self, PtosParams, PTOS_SPECS)
        self._safety = DataclassParameters(self, SupervisionParams, SAFETY_SPECS)
        params, safety = self._ptos.value, self._safety.value
        self._controller = PtosController(params)
        self._supervisor = EncoderSupervisor(safety, params.T)
        self._edges = FaultEdges()
        self._target: float | None = None
        self._last: ControlOutput = _ZERO  # the last published output
        self._sample: tuple[float, Time, int] | None = None
        self._command = CurrentCommand()
        self._state = ControllerState()
        self._command_pub = self.create_publisher(CurrentCommand, "iq_command", LOOP_DEPTH)
        self._state_pub = self.create_publisher(ControllerState, "controller_state", LOOP_DEPTH)
        # the set-point first: when both are ready in one wait, the executor takes them in
        # creation order, so a set-point due at a sample is in place when the sample arrives
        self.create_subscription(Float64, "setpoint", self._on_setpoint, 10)
        self.create_subscription(JointState, "encoder", self._on_encoder, 10)
        self._sample_triggered = safety.trigger == "sample"
        if self._sample_triggered:
            self.create_timer(params.T, self._on_watchdog)  # timeout seen within T
        else:
            self.create_timer(params.T, self._on_timer)
        self.get_logger().info(
            f"PTOS controller: T = {params.T} s, trigger = {safety.trigger}, "
            f"k1 = {params.k1:.4g}, k2 = {params.k2:.4g}, J_p = {params.J_p:.4g}, v_max = {params.v_max}")

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # --- inputs -------------------------------------------------------------------------
    def _on_encoder(self, msg: JointState) -> None:
        y = float(msg.position[0]) if len(msg.position) else math.nan
        bits = self._supervisor.sample(y, _seconds(msg.header.stamp), self._now())
        self._sample = (y, msg.header.stamp, bits)
        if self._sample_triggered:
            self._cycle()

    def _on_setpoint(self, msg: Float64) -> None:
        reason = setpoint_rejection(msg.data, self._safety.value)
        if reason is not None:
            target = "none" if self._target is None else f"{self._target} rad"
            self.get_logger().warning(f"rejected: {reason}; keeping target {target}")
            return
        self._target = float(msg.data)
        self.get_logger().info(f"target {self._target} rad")

    def _on_timer(self) -> None:
        if self._supervisor.timed_out(self._now()):
            self._timeout_cycle()
        elif self._sample is not None:
            self._cycle()

    def _on_watchdog(self) -> None:
        if self._supervisor.timed_out(self._now()):
            self._timeout_cycle()

    # --- cycles -------------------------------------------------------------------------
    def _apply_pending(self) -> None:
        params = self._ptos.take_pending()
        if params is not None:
            self._controller.set_params(params)
            self.get_logger().info(f"parameters applied: {params}")
        safety = self._safety.take_pending()
        if safety is not None:
            self._supervisor.params = safety
            self.get_logger().info(f"safety parameters applied: {safety}")

    def _cycle(self) -> None:
        y, stamp, bits = self._sample
        self._apply_pending()
        recovered = self._edges.active & FAULT_ENCODER_TIMEOUT
        self._log_faults(bits)
        if bits != FAULT_NONE:
            out = self._controller.step_fault(None, self._target)
        elif self._target is None and self._safety.value.hold_on_start:
            self._controller.reset(y)
            self._target = y
            self.get_logger().info(f"holding the start position {y} rad until a set-point arrives")
            out = self._controller.step(y, self._target)
        elif self._target is None:
            self._controller.reset(y)
            out = _ZERO
        else:
            if recovered:  # after a gap the estimates are stale: restart at the sample
                self._controller.reset(y)
            out = self._controller.step(y, self._target)
        self._publish(stamp, y, out, bits)

    def _timeout_cycle(self) -> None:
        self._apply_pending()
        self._log_faults(FAULT_ENCODER_TIMEOUT)
        self._supervisor.forget()
        out = self._controller.step_fault(None, self._target)
        y = self._sample[0] if self._sample is not None else math.nan
        self._publish(self.get_clock().now().to_msg(), y, out, FAULT_ENCODER_TIMEOUT)

    def _log_faults(self, bits: int) -> None:
        self._edges.report(bits, self.get_logger(), consequence=": commanding 0 A")

    def _publish(self, stamp: Time, y: float, out: ControlOutput, bits: int) -> None:
        self._last = out
        command = self._command
        command.header.stamp = stamp
        command.iq = out.u_applied
        self._command_pub.publish(command)
        state = self._state
        state.header.stamp = stamp
        state.setpoint = math.nan if self._target is None else self._target
        state.position = y
        state.error = out.e
        state.velocity_estimate = out.v_hat
        state.disturbance_estimate = out.d_hat
        state.u_unsaturated = out.u_unsaturated
        state.u_applied = out.u_applied
        state.mode = int(out.mode)
        state.fault_bits = bits
        self._state_pub.publish(state)

    def shutdown(self) -> None:
        """Last words: command 0 A and wait (bounded) until the subscribers have it."""
        # 0 A; the estimates stay what they were (they did not become zero)
        last = self._last._replace(u_applied=0.0, u_unsaturated=0.0, mode=Mode.IDLE)
        self._publish(self.get_clock().now().to_msg(),
                      self._sample[0] if self._sample else math.nan, last, FAULT_NONE)
        self._command_pub.wait_for_all_acked(Duration(seconds=0.5))
        self.get_logger().info("stopped: last command 0 A")
