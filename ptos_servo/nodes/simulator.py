"""The motor simulator node: wiring of a :class:`~ptos_sim.plant.Plant` to DDS.

Topics (relative names): subscribes ``iq_command`` (ptos_msgs/CurrentCommand) and
``load_torque`` (std_msgs/Float64 [N m], steps of T_L); publishes ``encoder``
(sensor_msgs/JointState, position[0] = encoder angle [rad]) every ``period`` and
``motor_state`` (ptos_msgs/MotorState) at ``motor_state_rate``. In lockstep mode it also
publishes ``/clock`` (run the controller with ``use_sim_time:=true``).

* realtime: a wall-clock timer publishes a sample every period; the plant is integrated up
  to each command's arrival time with the previous command, then with the new one (a drive
  applies a reference when it receives it); a command older than ``command_timeout`` gives
  i_q* = 0. Until the first command arrives the rotor is held, as by a drive's holding
  brake before servo-on: a load torque does not turn an axis nobody controls yet.
* lockstep: sample k is stamped k * period on /clock; the plant advances one period, with
  the command whose stamp equals sample k's, only once that command has arrived
  (:class:`~ptos_sim.stepping.LockstepGate`); no answer within ``lockstep_timeout`` of wall
  time logs a fault and steps with 0 A. Deterministic, and as fast as the loop can answer.
  With ``setpoint_period`` the sample of each instant a set-point is due is held back until
  the simulator has seen that set-point on ``setpoint`` (so the controller steps with it at
  exactly that sample, run after run); at ``stop_time`` /clock is published once more and
  the run ends (:class:`~ptos_sim.stepping.LockstepSchedule`).

Parameters: :class:`~ptos_sim.stepping.SimulatorSettings` and
:class:`~ptos_sim.params.PmsmConfig` (dotted: ``motor.k_t``, ``encoder.counts_per_rev``,
...); ``load_torque`` is changeable at run time, the rest is read-only.
"""

from __future__ import annotations

import math
import time

from builtin_interfaces.msg import Time
from ptos_msgs.msg import CurrentCommand, MotorState
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ptos_servo.errors import ParameterError
from ptos_servo.nodes.parameters import DataclassParameters, Spec, reject_undeclared
from ptos_servo.nodes.qos import LOOP_DEPTH
from ptos_servo.supervision import FaultEdges
from ptos_sim.params import PmsmConfig
from ptos_sim.stepping import (FAULT_COMMAND_TIMEOUT, FAULT_LOCKSTEP_TIMEOUT, FAULT_NAMES,
                               CommandHold, LockstepGate, LockstepSchedule, SimulatorSettings,
                               make_plant)

_RO = True
SETTINGS_SPECS: dict[str, Spec] = {
    "plant": Spec("pmsm (model (22) with current loops) | double_integrator (1)", read_only=_RO),
    "mode": Spec("realtime (wall clock) | lockstep (publishes /clock)", read_only=_RO),
    "period": Spec("encoder sample period (the controller's T)", "s", 1e-5, 1.0, read_only=_RO),
    "motor_state_rate": Spec("MotorState publication rate", "Hz", 0.0, 1e5, read_only=_RO),
    "command_timeout": Spec("realtime: i_q* = 0 after this long without a command", "s", 0.0, 10.0),
    "lockstep_timeout": Spec("lockstep: wall time to wait for the answering command", "s", 0.0, 60.0),
    "lockstep_start_delay": Spec("lockstep: wall time from discovery to the first sample", "s",
                                 0.0, 60.0, read_only=_RO),
    "lockstep_subscribers": Spec("lockstep: encoder subscribers to discover before t = 0", "1",
                                 1, 100, read_only=_RO),
    "stop_time": Spec("lockstep: simulated time at which the run ends (.inf: never)", "s",
                      read_only=_RO),
    "setpoint_period": Spec("lockstep: a set-point is due at every multiple of this simulated "
                            "time (0: none); its sample waits for it", "s", 0.0, 1e6, read_only=_RO),
}

#: Lockstep: wall time [s] between seeing a due set-point and publishing its sample, for
#: the controller's copy of the set-point to arrive first (both leave the driver together;
#: loopback delivery takes tens of microseconds).
SETPOINT_SETTLE = 0.003


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class SimulatorNode(Node):
    """Simulated servo axis (PMSM or double integrator) in real time or lockstep."""

    def __init__(self, **kwargs) -> None:
        super().__init__("simulator", **kwargs)
        self._settings = DataclassParameters(self, SimulatorSettings, SETTINGS_SPECS)
        self._config = DataclassParameters(self, PmsmConfig)
        reject_undeclared(self)
        s = self._settings.value
        self._plant, self._load = make_plant(s, self._config.value)
        self._plant.reset()
        self._every = s.motor_state_every
        self._period_ns = round(s.period * 1e9)
        self._k = 0
        self._edges = FaultEdges()
        self._encoder = JointState(name=["rotor"], position=[0.0])
        self._encoder_pub = self.create_publisher(JointState, "encoder", LOOP_DEPTH)
        self._state_pub = self.create_publisher(MotorState, "motor_state", LOOP_DEPTH)
        self.create_subscription(Float64, "load_torque", self._on_load_torque, 10)
        self._lockstep = s.mode == "lockstep"
        if self._lockstep:
            self._clock_pub = self.create_publisher(Clock, "/clock", 10)
            self._gate = LockstepGate(s.lockstep_timeout)
            self._discovered_at: float | None = None
            self._running = False
            self._schedule = LockstepSchedule(s)
            self._setpoints_seen = 0
            self._held_since: float | None = None  # a sample waiting for its set-point
            self._ended = False
            if s.setpoint_period:
                self.create_subscription(Float64, "setpoint", self._on_setpoint, 10)
            self.create_subscription(CurrentCommand, "iq_command", self._on_lockstep_command, 10)
            self.create_timer(0.01, self._on_lockstep_watch)
        else:
            self._hold = CommandHold(s.command_timeout)
            self._iq = 0.0
            self._t_plant = self._wall()
            self._released = False  # see _advance_to
            self.create_subscription(CurrentCommand, "iq_command", self._on_realtime_command, 10)
            self.create_timer(s.period, self._on_realtime_tick)
        self.get_logger().info(f"simulator: plant = {s.plant}, mode = {s.mode}, period = {s.period} s")

    def _wall(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # --- parameters and load ------------------------------------------------------------
    def _apply_pending(self) -> None:
        settings = self._settings.take_pending()
        if settings is not None:
            if self._lockstep:
                self._gate.timeout = settings.lockstep_timeout
            else:
                self._hold.timeout = settings.command_timeout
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

    def _log_faults(self, bits: int) -> None:
        self._edges.report(bits, self.get_logger(), FAULT_NAMES)

    # --- publication --------------------------------------------------------------------
    def _publish_sample(self, stamp: Time) -> None:
        msg = self._encoder
        msg.header.stamp = stamp
        msg.position[0] = self._plant.encoder_position()
        self._encoder_pub.publish(msg)
        if self._k % self._every == 0:
            state = MotorState(**self._plant.state())
            state.header.stamp = stamp
            self._state_pub.publish(state)
        self._k += 1

    # --- real time ----------------------------------------------------------------------
    def _advance_to(self, now: float) -> None:
        if not self._released:  # the holding brake: the rotor stays where it is
            self._t_plant = now
        elif now > self._t_plant:
            self._plant.advance(self._iq, now - self._t_plant)
            self._t_plant = now

    def _on_realtime_command(self, msg: CurrentCommand) -> None:
        now = self._wall()
        self._advance_to(now)
        if self._hold.receive(msg.iq, now):
            if not self._released:
                self._released = True
                self.get_logger().info("first i_q command: holding brake released")
            self._iq = self._hold.current(now)

    def _on_realtime_tick(self) -> None:
        self._apply_pending()
        now = self._wall()
        self._advance_to(now)
        stale = self._released and self._hold.stale(now)
        self._log_faults(FAULT_COMMAND_TIMEOUT if stale else 0)
        self._iq = self._hold.current(now)
        self._publish_sample(self.get_clock().now().to_msg())

    # --- lockstep -----------------------------------------------------------------------
    def _lockstep_sample(self) -> None:
        ns = self._k * self._period_ns
        self._clock_pub.publish(Clock(clock=_stamp(ns)))
        if self._schedule.ends(self._k):
            self._ended = True
            self.get_logger().info(f"lockstep: stop_time reached at t = {ns * 1e-9:.6f} s")
        elif self._setpoints_seen < self._schedule.setpoints_due(self._k):
            self._held_since = self._wall()  # released by _on_setpoint or the watch timer
        else:
            self._release_sample()

    def _release_sample(self) -> None:
        self._held_since = None
        ns = self._k * self._period_ns
        self._publish_sample(_stamp(ns))
        self._gate.sent(ns, self._wall())

    def _on_setpoint(self, _msg: Float64) -> None:
        self._setpoints_seen += 1
        if self._held_since is not None and self._setpoints_seen >= self._schedule.setpoints_due(self._k):
            # the controller gets the same set-point from the driver on its own path; give it
            # that long to arrive before the sample it must be applied to
            time.sleep(SETPOINT_SETTLE)
            self._release_sample()

    def _lockstep_advance(self, iq: float) -> None:
        self._apply_pending()
        self._plant.advance(iq, self._settings.value.period)
        self._lockstep_sample()

    def _on_lockstep_command(self, msg: CurrentCommand) -> None:
        stamp = msg.header.stamp
        if self._gate.answers(stamp.sec * 1_000_000_000 + stamp.nanosec):
            self._log_faults(0)
            self._lockstep_advance(msg.iq if math.isfinite(msg.iq) else 0.0)

    def _on_lockstep_watch(self) -> None:
        now = self._wall()
        if self._held_since is not None and now - self._held_since > self._gate.timeout:
            self.get_logger().warning(
                f"lockstep: the set-point due at t = {self._k * self._period_ns * 1e-9:.6f} s "
                f"did not arrive within lockstep_timeout; going on without it")
            self._setpoints_seen = self._schedule.setpoints_due(self._k)
            self._release_sample()
            return
        if self._ended:
            return
        if self._running:
            if self._gate.expired(now):
                self._log_faults(FAULT_LOCKSTEP_TIMEOUT)
                self._lockstep_advance(0.0)
            return
        ready = (self.count_subscribers("encoder") >= self._settings.value.lockstep_subscribers
                 and self.count_publishers("iq_command") > 0)
        if not ready:
            self._discovered_at = None
        elif self._discovered_at is None:
            self._discovered_at = now
        elif now - self._discovered_at >= self._settings.value.lockstep_start_delay:
            self._running = True
            self.get_logger().info("lockstep: controller found, starting at t = 0")
            self._lockstep_sample()

    def shutdown(self) -> None:
        """Nothing to hand over: the plant just stops being simulated."""
        self.get_logger().info(f"stopped after {self._k} samples")
