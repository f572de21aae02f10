"""One controller process serving every axis of a bus: wiring of :class:`ptos_servo.drive.axes.AxisGroup`.

Where a fieldbus master publishes one JointState of all its drives' joints per cycle, one
process answers it instead of a controller node per axis (each of those costs a Python
process and a DDS participant, and reads every joint of every message).

Topics (relative names): subscribes ``encoder`` (sensor_msgs/JointState, the joints of
``joint_names``; stamped at the sample) and, per joint, ``<joint>/setpoint``
(std_msgs/Float64 [rad], taken at the joint's next sample); publishes ``iq_commands``
(ptos_msgs/CurrentCommands: one message per encoder message, stamped with its stamp, an
entry for each axis it carried) and, per joint, ``<joint>/controller_state``
(ptos_msgs/ControllerState) every cycle, and one ``/diagnostics`` status per axis once a
second of wall time (:func:`ptos_servo.diagnostics.drive_status`). Services
``~/<joint>/reset_fault`` (std_srvs/Trigger): leave that axis' latched fault. Parameters: the
fields of :class:`~ptos_servo.core.params.PtosParams` and
:class:`~ptos_servo.supervision.SupervisionParams` (shared by the axes), and
``joint_names`` (string array, read-only, at least one). The loop per axis is
:class:`~ptos_servo.drive.loop.ControlLoop`, as in the single-axis controller node; the
axes servo on at start (no lifecycle: not a managed node, no ``~/move_to``), the trigger is
the sample. SIGINT/SIGTERM: every axis brakes to rest (quick stop), then 0 A last.
"""

from __future__ import annotations

import functools
import math
import time
from typing import Any

from builtin_interfaces.msg import Time
from ptos_msgs.msg import ControllerState, CurrentCommands
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from ptos_servo.core.params import PtosParams
from ptos_servo.diagnostics import FaultTimes, LoopHealth, Status, drive_status
from ptos_servo.drive.axes import AxisGroup, Outputs, check_joint_names
from ptos_servo.drive.state import LoopOutput
from ptos_servo.nodes.controller import fill_state
from ptos_servo.nodes.diagnostics import DiagnosticsPublisher
from ptos_servo.nodes.parameters import DataclassParameters, reject_undeclared
from ptos_servo.nodes.qos import LOOP_QOS
from ptos_servo.supervision import FAULT_NAMES, SupervisionParams


def _seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class _Axis:
    """One axis' ROS side: its state publisher and message, diagnostics bookkeeping."""

    def __init__(self, node: Node, joint: str, period: float) -> None:
        self.joint = joint
        self.state_pub = node.create_publisher(ControllerState, f"{joint}/controller_state", LOOP_QOS)
        self.state = ControllerState()
        self.health = LoopHealth(period)
        self.faults = FaultTimes()
        self.bits = 0
        self.last: LoopOutput | None = None


class AxesControllerNode(Node):
    """The robust PTOS servo drive for every joint of one encoder JointState."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("axes_controller", **kwargs)
        self._ptos = DataclassParameters(self, PtosParams)
        self._safety = DataclassParameters(self, SupervisionParams)
        names = self.declare_parameter(
            "joint_names", [""], ParameterDescriptor(
                type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
                description="the joints of the encoder JointState this process serves (one "
                            "control loop each; topics <joint>/setpoint, "
                            "<joint>/controller_state)")).value
        reject_undeclared(self)
        joints = check_joint_names([n for n in names if n])
        params = self._ptos.value
        self._period = params.T
        self._stamp_is_wall = not self.get_parameter("use_sim_time").value
        logger = self.get_logger()
        self._group = AxisGroup(joints, params, self._safety.value, self._now(),
                                lambda joint: logger.get_child(joint))
        self._axes = {j: _Axis(self, j, params.T) for j in joints}
        self._commands = CurrentCommands()
        self._command_pub = self.create_publisher(CurrentCommands, "iq_commands", LOOP_QOS)
        self._diagnostics = []
        for joint in joints:
            self.create_subscription(Float64, f"{joint}/setpoint",
                                     functools.partial(self._on_setpoint, joint), 10)
            self.create_service(Trigger, f"~/{joint}/reset_fault",
                                functools.partial(self._on_reset, joint))
            self._diagnostics.append(DiagnosticsPublisher(
                self, f"{self.get_fully_qualified_name()}: servo drive {joint}", joint,
                functools.partial(self._status, joint)))
        events = SubscriptionEventCallbacks(matched=self._on_matched)
        self._encoder_sub = self.create_subscription(JointState, "encoder", self._on_encoder, 10,
                                                     event_callbacks=events)
        self.create_timer(params.T, self._on_watchdog)
        self.get_logger().info(f"serving {len(joints)} axes: {', '.join(joints)}")

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # --- inputs -------------------------------------------------------------------------
    def _on_matched(self, info: Any) -> None:
        self._group.set_sources(info.current_count)

    def _on_setpoint(self, joint: str, msg: Float64) -> None:
        self._group.loops[joint].setpoint(msg.data, self._now())

    def _on_reset(self, joint: str, _request: Trigger.Request,
                  response: Trigger.Response) -> Trigger.Response:
        self._group.set_sources(self._encoder_sub.get_publisher_count())
        response.success, response.message = self._group.loops[joint].reset_fault(self._now())
        return response

    def _apply_pending(self, now: float) -> None:
        params, safety = self._ptos.take_pending(), self._safety.take_pending()
        if params is not None or safety is not None:
            self._group.configure(params, safety, now)

    def _on_encoder(self, msg: JointState) -> None:
        now = self._now()
        wall = time.monotonic()
        self._apply_pending(now)
        stamp = _seconds(msg.header.stamp)
        sample_ref = stamp if self._stamp_is_wall else time.time()
        outputs = self._group.on_message(msg.name, msg.position, stamp, max(now, stamp))
        for joint, _out in outputs:
            self._axes[joint].health.sample(wall)
        self._publish(msg.header.stamp, outputs)
        latency = time.time() - sample_ref
        u_max = self._ptos.value.u_max
        for joint, out in outputs:
            if out.command:
                self._axes[joint].health.command(wall, latency, out.u_applied,
                                                 abs(out.u_applied) >= u_max * (1.0 - 1e-9))

    def _on_watchdog(self) -> None:
        now = self._now()
        outputs = self._group.watchdog(now)
        if outputs:
            self._publish(self.get_clock().now().to_msg(), outputs)

    # --- outputs ------------------------------------------------------------------------
    def _publish(self, stamp: Time, outputs: Outputs) -> None:
        """One CurrentCommands of the outputs that command, each axis' controller_state."""
        commands = self._commands
        commands.header.stamp = stamp
        commands.joint_names = [j for j, out in outputs if out.command]
        commands.iq = [out.u_applied for _j, out in outputs if out.command]
        if commands.joint_names:
            self._command_pub.publish(commands)
        now = self._now()
        for joint, out in outputs:
            axis = self._axes[joint]
            axis.last = out
            if out.fault_bits != axis.bits:
                axis.bits = out.fault_bits
                axis.faults.update(out.fault_bits, now)
            axis.state_pub.publish(fill_state(axis.state, stamp, out, math.nan))

    def _status(self, joint: str) -> Status:
        axis, params = self._axes[joint], self._ptos.value
        out = axis.last
        return drive_status(
            mode=0 if out is None else out.mode, faults=axis.faults,
            summary=axis.health.summary(time.monotonic()), names=FAULT_NAMES, period=params.T,
            realtime=self._stamp_is_wall, d_hat=math.nan if out is None else out.d_hat,
            u_max=params.u_max, current_limit=params.current_limit,
            position=math.nan if out is None else out.position,
            target=math.nan if out is None else out.setpoint, joint=joint)

    # --- stopping -----------------------------------------------------------------------
    def request_stop(self) -> float:
        """SIGINT/SIGTERM: every axis brakes to rest; the longest wall time it may take [s]."""
        bound = self._group.quick_stop(self._now())
        return bound * (3.0 if self.get_parameter("use_sim_time").value else 1.0) + 0.1

    def stop_done(self) -> bool:
        return self._group.stop_done()

    def shutdown(self) -> None:
        """0 A on every axis last, delivered (bounded)."""
        positions = {j: a.state.position for j, a in self._axes.items()}
        self._publish(self.get_clock().now().to_msg(), self._group.last_words(positions))
        self._command_pub.wait_for_all_acked(Duration(seconds=0.5))
        self.get_logger().info("stopped: last commands 0 A")
