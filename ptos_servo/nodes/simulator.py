"""The motor simulator node: wiring of a :class:`~ptos_sim.plant.Plant` to DDS.

Topics (relative names): subscribes ``iq_command`` (ptos_msgs/CurrentCommand) and
``load_torque`` (std_msgs/Float64 [N m], steps of T_L); publishes ``encoder``
(sensor_msgs/JointState, position[0] = encoder angle [rad]) every ``period`` and
``motor_state`` (ptos_msgs/MotorState: the true state, the drive's applied reference
``iq_ref`` and its counts of clamped and refused commands) at ``motor_state_rate``. Once a
second of wall time it publishes its health on ``/diagnostics`` (samples, the round trip
sample -> answering command, current-limit margin, the true disturbance;
:mod:`ptos_servo.diagnostics`); ``encoder`` and ``iq_command`` take QoS overrides
(``qos_overrides./<topic>.publisher|subscription.reliability|history|depth``). In
lockstep mode it also publishes ``/clock`` (run the controller with ``use_sim_time:=true``).

Every decision is the mode's strategy's (pure, unit-tested without DDS); this node only
converts messages and times and publishes what the strategy returns
(:class:`~ptos_sim.sampling.StepOutput`):

* realtime (:mod:`ptos_sim.realtime`): a timer on the node's clock publishes a sample every
  period; the plant is integrated to each command's arrival; holding brake until the first
  command; i_q* = 0 after ``command_timeout``.
* lockstep (:mod:`ptos_sim.lockstep`): sample k stamped k * period on /clock, the plant
  advanced once the command answering it arrived (0 A after ``lockstep_timeout`` of wall
  time); set-point barriers (``setpoint_period``) and the end (``stop_time``).

In both modes the drive refuses non-finite i_q* (the last valid reference stays) and clamps
the rest to ±``current_limit`` (:mod:`ptos_sim.command`), one log line per burst. The
iq_command subscription's matched event counts the publishers on it: a second one (two
controllers on one axis) latches FAULT_MULTIPLE_MASTERS -- every command taken as 0 A until
the simulator restarts, reported on ``motor_state.fault_bits``, in the log and on
``/diagnostics`` (ERROR).

Parameters: :class:`~ptos_sim.stepping.SimulatorSettings` and
:class:`~ptos_sim.params.PmsmConfig` (dotted: ``motor.k_t``, ``encoder.counts_per_rev``,
...); ``load_torque`` and the timeouts are changeable at run time, the rest is read-only.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from typing import Any

from builtin_interfaces.msg import Time
from ptos_msgs.msg import CurrentCommand, MotorState
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ptos_servo.diagnostics import FaultTimes, LoopHealth, Status, simulator_status
from ptos_servo.errors import ParameterError
from ptos_servo.nodes.diagnostics import DiagnosticsPublisher, overridable
from ptos_servo.nodes.parameters import DataclassParameters, reject_undeclared
from ptos_servo.nodes.qos import LOOP_QOS, wait_all_acked
from ptos_servo.supervision import FaultEdges
from ptos_sim.lockstep import LockstepStrategy
from ptos_sim.params import PmsmConfig
from ptos_sim.realtime import RealtimeStrategy
from ptos_sim.sampling import Sample, StepOutput
from ptos_sim.stepping import FAULT_NAMES, SimulatorSettings, make_plant


#: Published samples remembered for the round trip of their answers (a second at 500 Hz)
SENT_KEPT = 500


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class SimulatorNode(Node):
    """Simulated servo axis (PMSM or double integrator) in real time or lockstep: converts
    messages and times for its strategy (:class:`~ptos_sim.realtime.RealtimeStrategy` or
    :class:`~ptos_sim.lockstep.LockstepStrategy`) and publishes what it returns."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("simulator", **kwargs)
        self._settings = DataclassParameters(self, SimulatorSettings)
        self._config = DataclassParameters(self, PmsmConfig)
        reject_undeclared(self)
        s = self._settings.value
        plant, self._load = make_plant(s, self._config.value)
        plant.reset()
        self._edges = FaultEdges()
        self._encoder = JointState(name=["rotor"], position=[0.0])
        self._encoder_pub = self.create_publisher(JointState, "encoder", LOOP_QOS,
                                                  qos_overriding_options=overridable())
        self._init_diagnostics(s)
        self._state_pub = self.create_publisher(MotorState, "motor_state", LOOP_QOS)
        self.create_subscription(Float64, "load_torque", self._on_load_torque, 10)
        self._clock_pub = self.create_publisher(Clock, "/clock", 10) if s.mode == "lockstep" else None
        self._strategy: RealtimeStrategy | LockstepStrategy
        if s.mode == "lockstep":
            self._strategy = self._wire_lockstep(LockstepStrategy(plant, s), s)
        else:
            self._strategy = self._wire_realtime(RealtimeStrategy(plant, s, self._clock_ns()), s)
        self.get_logger().info(f"simulator: plant = {s.plant}, mode = {s.mode}, period = {s.period} s, "
                               f"current_limit = {s.current_limit} A")

    def _clock_ns(self) -> int:
        """The node's clock [ns] (system time in real time; /clock under use_sim_time)."""
        return self.get_clock().now().nanoseconds

    @staticmethod
    def _wall() -> float:
        """Wall (monotonic) time [s]: the lockstep timeouts and the log pacing."""
        return time.monotonic()

    # --- parameters and load ------------------------------------------------------------
    def _apply_pending(self) -> None:
        settings = self._settings.take_pending()
        if settings is not None:
            self._strategy.update(settings)
        config = self._config.take_pending()
        if config is not None:
            self._load.set(config.load_torque)
            self.get_logger().info(f"load torque {config.load_torque} N m")

    def _on_load_torque(self, msg: Float64) -> None:
        try:
            self._load.set(msg.data)
        except ParameterError as err:
            self.get_logger().warning(f"rejected: {err}")
            return
        self.get_logger().info(f"load torque {msg.data} N m")

    # --- carrying out a strategy's output -------------------------------------------------
    def _carry_out(self, out: StepOutput) -> None:
        """Faults, log lines, /clock, sample: in that order (see ptos_sim.sampling)."""
        logger = self.get_logger()
        if out.faults is not None:
            self._edges.report(out.faults, logger, FAULT_NAMES)
            self._fault_times.update(out.faults, self._clock_ns() * 1e-9)
        for note in out.notes:  # one call site per severity (rclpy requires it)
            if note.level == "warning":
                logger.warning(note.text)
            else:
                logger.info(note.text)
        if out.clock_ns is not None and self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=_stamp(out.clock_ns)))
        if out.sample is not None:
            self._publish(out.sample)

    def _publish(self, sample: Sample) -> None:
        stamp = _stamp(sample.stamp_ns)
        msg = self._encoder
        msg.header.stamp = stamp
        msg.position[0] = sample.position
        self._encoder_pub.publish(msg)
        self._published(sample.stamp_ns)
        if sample.motor_state is not None:
            state = MotorState(**sample.motor_state)
            state.header.stamp = stamp
            self._state_pub.publish(state)

    # --- the two modes' wiring: callbacks bound to their strategy ----------------------------
    def _wire_realtime(self, strategy: RealtimeStrategy, s: SimulatorSettings) -> RealtimeStrategy:
        """iq_command and a timer every period, both on the node's clock."""
        def on_command(msg: CurrentCommand) -> None:
            self._answered(msg)
            self._carry_out(strategy.command(msg.iq, self._clock_ns()))

        def on_tick() -> None:
            self._apply_pending()
            self._carry_out(strategy.tick(self._clock_ns()))

        self._command_subscription(on_command)
        self.create_timer(s.period, on_tick)
        return strategy

    def _wire_lockstep(self, strategy: LockstepStrategy, s: SimulatorSettings) -> LockstepStrategy:
        """iq_command (stamped answers), setpoint (with setpoint_period) and a 10 ms watch
        timer on wall time that starts the run and times out what does not come."""
        def on_command(msg: CurrentCommand) -> None:
            self._answered(msg)
            self._apply_pending()
            self._carry_out(strategy.command(msg.iq, _ns(msg.header.stamp), self._wall()))

        def on_setpoint(_msg: Float64) -> None:
            self._carry_out(strategy.setpoint(self._wall()))

        def ready() -> bool:
            """Discovery is complete: this node's encoder (and motor_state) publisher matched
            to the subscriptions to wait for, its iq_command subscription to a publisher (and,
            with set-point barriers, its setpoint subscription to the driver), and the graph
            shows the recorders on the controller's topics (iq_command: this node too)."""
            recorders = s.lockstep_recorders
            return (self._encoder_pub.get_subscription_count() >= s.lockstep_subscribers
                    and self._state_pub.get_subscription_count() >= recorders
                    and commands.get_publisher_count() > 0
                    and self.count_subscribers("iq_command") >= 1 + recorders
                    and self.count_subscribers("controller_state") >= recorders
                    and (setpoints is None or setpoints.get_publisher_count() > 0))

        def on_watch() -> None:
            self._apply_pending()
            self._carry_out(strategy.watch(self._wall(), ready))

        setpoints = (self.create_subscription(Float64, "setpoint", on_setpoint, 10)
                     if s.setpoint_period else None)
        commands = self._command_subscription(on_command)
        self.create_timer(0.01, on_watch)
        return strategy

    def _command_subscription(self, on_command: Any) -> Any:
        """The iq_command subscription; its matched event counts the commanders (publishers):
        more than one is the strategy's latched FAULT_MULTIPLE_MASTERS (0 A from then on)."""
        def on_matched(info: Any) -> None:
            self.get_logger().info(f"iq_command publishers: {info.current_count}")
            self._carry_out(self._strategy.command_sources(info.current_count))

        return self.create_subscription(
            CurrentCommand, "iq_command", on_command, 10, qos_overriding_options=overridable(),
            event_callbacks=SubscriptionEventCallbacks(matched=on_matched))

    # --- diagnostics ----------------------------------------------------------------------
    def _init_diagnostics(self, s: SimulatorSettings) -> None:
        """The loop health and /diagnostics (1 Hz, wall time)."""
        self._health = LoopHealth(s.period)
        self._fault_times = FaultTimes()
        self._sent: OrderedDict[int, float] = OrderedDict()  # stamp [ns] -> wall time published
        self._diagnostics = DiagnosticsPublisher(
            self, f"{self.get_fully_qualified_name()}: motor simulator", f"simulated {s.plant}",
            self._diagnostic_status)

    def _published(self, stamp_ns: int) -> None:
        """A sample was published (loop health; the round trip counts from here)."""
        now = time.monotonic()
        self._health.sample(now)
        sent = self._sent
        sent[stamp_ns] = now
        if len(sent) > SENT_KEPT:
            sent.popitem(last=False)

    def _answered(self, msg: CurrentCommand) -> None:
        """A command arrived: its round trip when it answers a sample published here."""
        sent = self._sent.pop(_ns(msg.header.stamp), None)
        if sent is not None:
            now = time.monotonic()
            limit = self._settings.value.current_limit
            self._health.command(now, now - sent, msg.iq, math.isfinite(msg.iq) and abs(msg.iq) > limit)

    def _diagnostic_status(self) -> Status:
        s, strategy = self._settings.value, self._strategy
        state = strategy.plant.state()
        return simulator_status(
            mode=s.mode, plant=s.plant, faults=self._fault_times,
            summary=self._health.summary(time.monotonic()), names=FAULT_NAMES, period=s.period,
            iq_ref=strategy.iq_ref, current_limit=s.current_limit,
            disturbance=float(state.get("disturbance", math.nan)),
            load_torque=float(state.get("load_torque", math.nan)),
            clamped_total=strategy.limit.clamped, rejected_total=strategy.limit.rejected)

    def shutdown(self) -> None:
        """The plant stops being simulated; what it published reaches every subscriber (a
        recorder) first, bounded by ``last_words_timeout``."""
        timeout = self._settings.value.last_words_timeout
        acked = wait_all_acked((self._encoder_pub, self._state_pub), timeout)
        self.get_logger().info(f"stopped after {self._strategy.samples} samples" + ("" if acked else (
            f" (not yet acknowledged by every subscriber after {timeout} s)")))
