"""The 500 Hz robust PTOS servo drive node: wiring of :class:`ptos_servo.drive.loop.ControlLoop`.

Topics (relative names): subscribes ``encoder`` (sensor_msgs/JointState: the position [rad]
of the joint ``joint_name``, default the only or first one; a message without the named
joint is no sample, see :mod:`ptos_servo.drive.joint`) and ``setpoint`` (std_msgs/Float64
[rad]; taken at each sample); publishes ``iq_command`` (ptos_msgs/CurrentCommand, stamped
with the encoder sample it answers) and ``controller_state`` (ptos_msgs/ControllerState)
every cycle, and ``/diagnostics`` (diagnostic_msgs/DiagnosticArray) once a second of wall
time (:mod:`ptos_servo.diagnostics`). ``encoder``, ``setpoint`` and ``iq_command`` take QoS
overrides (``qos_overrides./<topic>.subscription|publisher.reliability|history|depth``).
Service ``~/reset_fault`` (std_srvs/Trigger): leave a latched FAULT (refused with a reason
while its cause persists); the axis then holds where it is. Action ``~/move_to``
(ptos_msgs/action/MoveTo): :mod:`ptos_servo.nodes.move_action`. Parameters: the fields
of :class:`~ptos_servo.core.params.PtosParams`, of
:class:`~ptos_servo.supervision.SupervisionParams` and of
:class:`~ptos_servo.drive.joint.EncoderInput` (each defined once, with its FieldSpec).

Trigger (``trigger`` parameter, read-only):

* ``sample`` (default): one control step per encoder sample, as a drive's encoder interrupt.
  The command answers exactly the sample it was computed from, with the least delay (no
  waiting for a timer phase), no sample is used twice or skipped when timer and encoder
  drift apart, and it is what makes lockstep simulation deterministic. A watchdog timer
  (period T) looks for the encoder timeout and publishes the fault state when no sample
  drives the loop.
* ``timer``: a 1/T timer on the node clock steps with the latest sample (a controller that
  owns the sampling instant; a late sample is reused, an early one overwritten).

The encoder subscription's matched event counts the publishers on ``encoder``; more than
one is a fault.

Lifecycle (a managed node, ``rclpy.lifecycle``; services ``~/change_state``,
``~/get_state``, ``~/get_available_states``, ``~/get_available_transitions``,
``~/get_transition_graph``): *configure* validates the parameters and builds the loop (the
observer designed; invalid parameters: FAILURE, one log line, stays unconfigured);
*activate* servos on, holding the present position (a latched fault must be reset first);
*deactivate* is the quick stop (brake to rest under control, then 0 A) and the transition
completes once the axis is at rest; *cleanup* drops the loop; *shutdown* sends 0 A last.
Outside ``active`` no torque: :class:`~ptos_servo.drive.lifecycle.LifecycleGate` (0 A,
mode DISABLED on controller_state; no iq_command at all until the servo was on once, so a
holding brake stays on). ``autostart`` (default true) configures and activates at start:
a bare ``ros2 run`` servos on as an unmanaged drive does. The transitions are
:class:`~ptos_servo.nodes.lifecycle.DriveLifecycle`'s. SIGINT/SIGTERM:
:meth:`ControllerNode.request_stop` starts the loop's quick stop (brake to rest, then 0 A),
:meth:`ControllerNode.shutdown` (the lifecycle's shutdown) sends 0 A last. Everything
beyond wiring is in :mod:`ptos_servo.drive`; all times come from the node clock, so
``use_sim_time`` works.
"""

from __future__ import annotations

import math
import time

from builtin_interfaces.msg import Time
from ptos_msgs.msg import ControllerState, CurrentCommand
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.lifecycle import LifecycleNode
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from ptos_servo.core.params import PtosParams
from ptos_servo.diagnostics import MODE_NOT_READY, FaultTimes, LoopHealth, Status, drive_status
from ptos_servo.drive.joint import EncoderInput, JointSelector
from ptos_servo.drive.lifecycle import LifecycleGate, LifecycleParams
from ptos_servo.drive.loop import ControlLoop, LoopOutput
from ptos_servo.drive.ratelimit import DeferredLogger, RateLimitedLog
from ptos_servo.nodes.lifecycle import DriveLifecycle
from ptos_servo.nodes.diagnostics import DiagnosticsPublisher, overridable, overridden_qos
from ptos_servo.nodes.move_action import MoveActionServer
from ptos_servo.nodes.parameters import DataclassParameters, reject_undeclared
from ptos_servo.nodes.qos import LOOP_QOS, wait_all_acked
from ptos_servo.errors import ParameterError
from ptos_servo.supervision import FAULT_NAMES, SupervisionParams


#: Lockstep with ``setpoint_period``: longest wall time a sample waits for its due set-point [s]
SETPOINT_WAIT = 5.0

#: set-points kept between two samples (older ones of a flood are dropped by the middleware)
SETPOINT_DEPTH = 5


def _seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def fill_state(state: ControllerState, stamp: Time, out: LoopOutput,
               latency: float) -> ControllerState:
    """``state`` (reused) holding one cycle's output, stamped; latency [s] (NaN: none)."""
    state.header.stamp = stamp
    state.setpoint = out.setpoint
    state.position = out.position
    state.error = out.e
    state.velocity_estimate = out.v_hat
    state.disturbance_estimate = out.d_hat
    state.u_unsaturated = out.u_unsaturated
    state.u_applied = out.u_applied
    state.mode = out.mode
    state.fault_bits = out.fault_bits
    state.command_latency = latency
    return state


class ControllerNode(DriveLifecycle, LifecycleNode):
    """Robust PTOS position servo drive (500 Hz by default), a managed node."""

    _last: LoopOutput | None  # the last output published (diagnostics)
    _bits: int  # its fault bits

    def __init__(self, **kwargs) -> None:
        super().__init__("controller", **kwargs)
        self._lifecycle = DataclassParameters(self, LifecycleParams)
        autostart = self._lifecycle.value.autostart
        # a managed start validates at configure; autostart refuses invalid values at once
        self._ptos = DataclassParameters(self, PtosParams, deferred=not autostart)
        self._safety = DataclassParameters(self, SupervisionParams, deferred=not autostart)
        self._input = DataclassParameters(self, EncoderInput, deferred=not autostart)
        reject_undeclared(self)
        self._gate = LifecycleGate()
        self._loop: ControlLoop | None = None  # built by configure
        period = self.get_parameter("T").value
        self._setpoint_period = self.get_parameter("setpoint_period").value  # read-only
        log_interval = self.get_parameter("log_interval").value
        self._lifecycle_log = RateLimitedLog(self.get_logger(), log_interval)
        # the loop's lines: held while a sample is answered, written after its command
        self._loop_log = DeferredLogger(self.get_logger())
        self._move = MoveActionServer(self, lambda: self._loop if self._gate.takes_setpoints else None,
                                      lambda: self._ptos.value)
        self._stamp: Time | None = None  # of the last encoder sample
        self._setpoints_taken = 0  # every set-point taken from the inbox (lockstep barrier)
        self._command = CurrentCommand()
        self._state = ControllerState()
        self._command_pub = self.create_publisher(CurrentCommand, "iq_command", LOOP_QOS,
                                                  qos_overriding_options=overridable())
        self._state_pub = self.create_publisher(ControllerState, "controller_state", LOOP_QOS)
        # set-points are taken at each sample, not by a callback of their own: a flood of
        # them then costs the loop at most SETPOINT_DEPTH takes a sample, not one Python
        # callback a message (10,000/s would starve the encoder callback). Their reader lives
        # on a node the executor does not spin, keeps the latest SETPOINT_DEPTH, and is
        # drained in order before each cycle, so a set-point due at a sample is in place when
        # the sample is processed.
        self._inbox = Node(f"{self.get_name()}_setpoint_inbox", namespace=self.get_namespace(),
                           context=self.context, use_global_arguments=False,
                           enable_rosout=False, start_parameter_services=False)
        self._setpoint_sub = self._inbox.create_subscription(
            Float64, self.resolve_topic_name("setpoint"), lambda _msg: None,
            overridden_qos(self, "setpoint", SETPOINT_DEPTH))
        self._init_diagnostics(period, log_interval)
        events = SubscriptionEventCallbacks(matched=self._on_matched)
        self._encoder_sub = self.create_subscription(
            JointState, "encoder", self._on_encoder, 10, event_callbacks=events,
            qos_overriding_options=overridable())
        self._sources = self.count_publishers(self._encoder_sub.topic_name)
        self.create_service(Trigger, "~/reset_fault", self._on_reset_fault)
        self._sample_triggered = self.get_parameter("trigger").value == "sample"
        self.create_timer(period, self._on_watchdog if self._sample_triggered else self._on_timer)
        if autostart:  # a bare `ros2 run`: servo on as an unmanaged drive would
            self.trigger_configure()
            self.trigger_activate()
        else:
            self.get_logger().info("lifecycle: unconfigured (autostart false), waiting for configure")

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # --- inputs -------------------------------------------------------------------------
    def _on_matched(self, info) -> None:
        """Publishers matched on ``encoder`` (current_count) changed."""
        self._sources = info.current_count
        if self._loop is not None:
            self._loop.set_sources(info.current_count)
        self.get_logger().info(f"encoder publishers: {info.current_count}")

    def _take_setpoint(self, now: float) -> None:
        """The set-points that arrived since the last cycle (the latest SETPOINT_DEPTH), in
        order, to the loop."""
        handle = self._setpoint_sub.handle
        with handle:
            for _ in range(SETPOINT_DEPTH):
                taken = handle.take_message(Float64, False)
                if taken is None:
                    return
                self._setpoints_taken += 1
                if self._gate.takes_setpoints and self._loop is not None:
                    self._loop.setpoint(taken[0].data, now)
                    self._move.preempt()
                else:
                    self._lifecycle_log.say(
                        "setpoint", "warning", f"set-point {taken[0].data} rad ignored: "
                        f"lifecycle state {self._gate.phase.name.lower()} (activate first)", now)

    def _await_due_setpoints(self, stamp: Time) -> None:
        """Lockstep (``setpoint_period`` > 0): the sample at a set-point's instant is used
        only once that set-point is here (taken from the inbox as it arrives, at most
        SETPOINT_WAIT of wall time), so it takes effect at exactly that sample, run after
        run; the set-point driver publishes it when /clock shows its instant. The sample
        count due by stamp t is floor(t / setpoint_period) + 1, as the simulator's schedule."""
        period_ns = round(self._setpoint_period * 1e9)
        if period_ns <= 0:
            return
        due = (stamp.sec * 1_000_000_000 + stamp.nanosec) // period_ns + 1
        deadline = time.monotonic() + SETPOINT_WAIT
        while self._setpoints_taken < due:
            if time.monotonic() > deadline:
                self.get_logger().warning(
                    f"lockstep: the set-point due at t = {_seconds(stamp):.6f} s did not arrive "
                    f"within {SETPOINT_WAIT} s; going on without it")
                self._setpoints_taken = due
                return
            time.sleep(0.0002)  # the message itself is the event; delivery takes ~0.1 ms
            self._take_setpoint(self._now())

    def _on_encoder(self, msg: JointState) -> None:
        self._loop_log.hold()
        try:
            self._answer(msg)
        finally:
            self._loop_log.release()

    def _answer(self, msg: JointState) -> None:
        """One encoder sample: take the set-points due, step the loop, publish."""
        now = self._now()
        y = self._joint.position(msg.name, msg.position, now)
        if y is None:  # the joint is absent: no sample (the encoder timeout counts on)
            self._health.rejected(time.monotonic())
            return
        self._sampled(msg.header.stamp)
        self._stamp = msg.header.stamp
        self._apply_pending(now)
        self._take_setpoint(now)
        self._await_due_setpoints(msg.header.stamp)
        if self._loop is None:  # unconfigured: no loop, the state is still reported
            self._publish(msg.header.stamp, self._gate.unconfigured(y))
            return
        stamp = _seconds(msg.header.stamp)
        # received at the later of the node clock and the stamp: in lockstep the stamp is the
        # simulated time itself, and /clock may reach this node after the sample it announces
        # (a node clock lagging the samples is no encoder timeout when it catches up)
        self._loop.receive(y, stamp, max(now, stamp))
        if self._sample_triggered:
            out = self._publish(msg.header.stamp, self._cycle(now), answers_sample=True)
            self._commanded(out)

    def _on_reset_fault(self, _request: Trigger.Request, response: Trigger.Response):
        # the reset judges the publishers matched now (the reader's present status), not the
        # count of the last matched event handled; a SIGKILLed publisher stays matched until
        # its DDS participant's lease expires, and rightly counts until then
        self._sources = self._encoder_sub.get_publisher_count()
        if self._loop is None:
            response.success, response.message = False, "refused: unconfigured (no control loop)"
            return response
        self._loop.set_sources(self._sources)
        response.success, response.message = self._loop.reset_fault(self._now())
        if response.success and not self._gate.drives:  # inactive: servo stays off
            self._loop.disable(self._now())
            response.message += " once activated (inactive: 0 A)"
        return response

    def _on_timer(self) -> None:
        now = self._now()
        self._apply_pending(now)
        self._take_setpoint(now)
        if self._loop is None:
            return
        out = self._loop.watchdog(now)
        if out is not None:
            self._publish(self.get_clock().now().to_msg(), out)
        elif self._loop.has_sample:
            out = self._publish(self._stamp, self._cycle(now), answers_sample=True)
            self._commanded(out)

    def _drain_encoder(self) -> None:
        """Process samples already waiting in the encoder reader: when this node itself was
        held up (a busy machine), the watchdog must not call its own delay an encoder
        timeout while the samples sit in the queue behind it."""
        handle = self._encoder_sub.handle
        while True:
            with handle:
                taken = handle.take_message(JointState, False)
            if taken is None:
                return
            self._on_encoder(taken[0])

    def _on_watchdog(self) -> None:
        self._drain_encoder()
        now = self._now()
        self._apply_pending(now)
        if self._loop is None or not self._loop.has_sample:
            self._take_setpoint(now)  # before the first sample (then each sample takes them)
        if self._loop is None:
            return
        out = self._loop.watchdog(now)
        if out is not None:
            self._publish(self.get_clock().now().to_msg(), out)

    # --- cycles -------------------------------------------------------------------------
    def _cycle(self, now: float) -> LoopOutput:
        """One loop step; outside ``active`` the loop is kept disabled (its observer fed,
        faults latching) and the gate makes the output 0 A."""
        out = self._loop.cycle(now)  # type: ignore[union-attr]  # callers checked
        if not self._gate.drives:
            self._loop.disable(now)  # type: ignore[union-attr]
        return out

    def _apply_pending(self, now: float) -> None:
        if self._loop is None:  # unconfigured: configure takes them (and validates)
            return
        params, safety = self._ptos.take_pending(), self._safety.take_pending()
        if params is not None or safety is not None:
            self._loop.configure(params, safety, now)
            self.get_logger().info(f"parameters applied: {params or ''} {safety or ''}")

    def _publish(self, stamp: Time, out: LoopOutput, answers_sample: bool = False) -> LoopOutput:
        """Publish ``out`` as the lifecycle state lets it out (the gate); returns that.
        ``answers_sample``: the cycle of the last sample (its state carries the latency)."""
        if not self._gate.publishes:
            return out
        out = self._gate.gate(out)
        self._last = out
        if out.fault_bits != self._bits:
            self._bits = out.fault_bits
            self._fault_times.update(out.fault_bits, self._now())
        latency = self._latency()
        if out.command:
            command = self._command
            command.header.stamp = stamp
            command.iq = out.u_applied
            self._command_pub.publish(command)
            if self._loop is not None:  # when it acts (the observer's measured timing)
                self._loop.commanded(latency, out.u_applied)
        state = fill_state(self._state, stamp, out, latency if answers_sample else math.nan)
        self._state_pub.publish(state)
        self._move.output(stamp, out)
        return out

    # --- diagnostics and encoder joint ----------------------------------------------------
    def _init_diagnostics(self, period: float, log_interval: float) -> None:
        """The joint selection, the loop health and /diagnostics (1 Hz, wall time)."""
        joint = self.get_parameter("joint_name").value
        self._joint = JointSelector(joint, RateLimitedLog(self.get_logger(), log_interval))
        self._health = LoopHealth(period)
        self._fault_times = FaultTimes()
        self._bits = 0
        self._last = None
        self._sample_ref = 0.0  # system time [s] a command's latency is counted from
        # lockstep: the stamps are simulated time; the latency counts from the arrival
        self._stamp_is_wall = not self.get_parameter("use_sim_time").value
        self._diagnostics = DiagnosticsPublisher(
            self, f"{self.get_fully_qualified_name()}: servo drive", joint or "encoder",
            self._diagnostic_status)

    def _sampled(self, stamp: Time) -> None:
        """An encoder sample arrived (loop health)."""
        self._health.sample(time.monotonic())
        self._sample_ref = _seconds(stamp) if self._stamp_is_wall else time.time()

    def _latency(self) -> float:
        """The time from the last sample to now [s] (ControllerState.command_latency):
        the system clock's against the sample's stamp in realtime, 0 in lockstep."""
        return time.time() - self._sample_ref if self._stamp_is_wall else 0.0

    def _commanded(self, out: LoopOutput) -> None:
        """The command answering the last sample was published (loop health)."""
        if out.command:
            u_max = self._ptos.value.u_max
            self._health.command(time.monotonic(), time.time() - self._sample_ref, out.u_applied,
                                 abs(out.u_applied) >= u_max * (1.0 - 1e-9))

    def _diagnostic_status(self) -> Status:
        out, params = self._last, self._design()
        return drive_status(
            mode=MODE_NOT_READY if out is None else out.mode, faults=self._fault_times,
            summary=self._health.summary(time.monotonic()), names=FAULT_NAMES, period=params.T,
            realtime=self._stamp_is_wall, d_hat=math.nan if out is None else out.d_hat,
            u_max=params.u_max, current_limit=params.current_limit,
            position=math.nan if out is None else out.position,
            target=math.nan if out is None else out.setpoint,
            joint=self.get_parameter("joint_name").value)

    def _design(self) -> PtosParams:
        """The PTOS design in use (the defaults' while unconfigured with invalid values)."""
        try:
            return self._ptos.value
        except ParameterError:
            return PtosParams()

    # --- stopping -----------------------------------------------------------------------
    def request_stop(self) -> float:
        """SIGINT/SIGTERM: start the quick stop; the longest wall time it may take [s].

        The loop bounds the stop on the node clock; on simulated time (lockstep, which may
        run slower than the wall clock on a busy machine) the wall bound is 3 times that.
        Not active: nothing to brake (0 s).
        """
        if self._loop is None or not self._gate.drives:
            return 0.0
        bound = self._loop.quick_stop(self._now())
        sim_time = self.get_parameter("use_sim_time").value
        return bound * (3.0 if sim_time else 1.0) + 0.1

    def stop_done(self) -> bool:
        """True when the quick stop is over (the loop commands 0 A)."""
        return self._loop is None or self._loop.stop_done()

    def shutdown(self) -> None:
        """Last words (the lifecycle's shutdown transition): command 0 A and wait (bounded)
        until the subscribers have it."""
        if self._gate.publishes:  # not finalized already (a shutdown transition)
            self.trigger_shutdown()

    def _last_words(self) -> None:
        """Command 0 A (once the servo was on: see the gate) and wait until it is delivered."""
        loop = self._loop
        if loop is not None:
            position = self._state.position if loop.has_sample else math.nan
            out = loop.last_words(position)
        else:
            out = self._gate.unconfigured(self._state.position)
        self._publish(self.get_clock().now().to_msg(), out)
        timeout = self._lifecycle.value.last_words_timeout
        acked = wait_all_acked((self._command_pub, self._state_pub), timeout)
        self.get_logger().info("stopped: last command 0 A" + ("" if acked else (
            f" (not yet acknowledged by every subscriber after {timeout} s)")))

    def destroy_node(self) -> None:
        self._move.destroy()  # first: rclpy's destroy_node leaves an action server alive
        self._inbox.destroy_node()
        super().destroy_node()
