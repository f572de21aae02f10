"""The CANopen master node: wiring of :class:`~ptos_servo.canopen.master.CanopenMaster`.

It stands where the simulator node stands: publishes ``encoder`` (sensor_msgs/JointState,
one message per SYNC carrying every drive's joint -- name ``joint_names[k]``, position from
0x6064 [rad], effort from 0x6077 [N m], velocity from 0x606C [rad/s] with
``map_velocity`` -- stamped at the SYNC it answers) and subscribes ``iq_command``
(ptos_msgs/CurrentCommand, with one drive) and ``iq_commands`` (ptos_msgs/CurrentCommands,
any number of drives, by joint name), writing 0x6071. Also ``drive_states``
(ptos_msgs/DriveStates: statusword, state, mode, last EMCY and latched fault of every
drive) and ``/diagnostics`` once a second (:func:`~ptos_servo.canopen.health.master_status`).

A managed node (``rclpy.lifecycle``): *configure* opens the bus (with ``emulate`` the
emulated drives of :mod:`ptos_sim.canopen` join it in this process first) and brings every
drive up step by step (:mod:`ptos_servo.canopen.startup`; a failure: one error line naming
drive, object and SDO abort code, FAILURE, unconfigured, nothing enabled); SYNC and the
samples then run; *activate* takes every drive to OPERATION ENABLED; *deactivate* is the
quick stop through the controlword, then SWITCH ON DISABLED; *cleanup* / *shutdown* switch
the drives off and close the bus. ``autostart`` (default true) configures and activates at
start. Services (std_srvs/Trigger, ros2_canopen's names): ``~/init`` (enable every drive),
``~/halt`` (quick stop), ``~/recover`` (fault reset, then back to where each drive was),
each refused with a reason when it cannot act. With ``emulate``, ``~/emulated_fault``
(std_msgs/String ``KIND[:NODE_ID]``) injects a fault into an emulated drive (test equipment).

Parameters: :class:`~ptos_servo.canopen.settings.MasterSettings`, ``node_ids`` and
``joint_names`` (lists), ``eds_file`` (the drives' object dictionary; empty: the shipped
CiA 402 EDS), the emulated drives' PMSM under ``emulated.`` (:class:`~ptos_sim.params.PmsmConfig`),
``autostart`` and ``last_words_timeout`` (:class:`~ptos_servo.drive.lifecycle.LifecycleParams`:
how long the end waits for every subscriber's acknowledgement of encoder and drive_states).
"""

from __future__ import annotations

import os
import time
from typing import Any

from builtin_interfaces.msg import Time
from ptos_msgs.msg import CurrentCommand, CurrentCommands, DriveStates
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from ptos_servo.canopen.cycle import Cycle
from ptos_servo.canopen.health import drive_states, master_status, summary
from ptos_servo.canopen.master import CanopenMaster
from ptos_servo.canopen.settings import MasterSettings, drive_specs
from ptos_servo.canopen.startup import StartupError
from ptos_servo.diagnostics import Status
from ptos_servo.drive.lifecycle import LifecycleParams
from ptos_servo.errors import ParameterError
from ptos_servo.nodes.diagnostics import DiagnosticsPublisher, overridable
from ptos_servo.nodes.parameters import DataclassParameters, reject_undeclared
from ptos_servo.nodes.qos import LOOP_QOS, wait_all_acked
from ptos_sim.canopen import EDS_PATH
from ptos_sim.params import PmsmConfig

_SUCCESS, _FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE

#: period of the master's own checks (heartbeats, SYNC, bus state) [s]
WATCH_PERIOD = 0.01


def realtime_process(priority: int) -> None:
    """Every thread of this process to SCHED_FIFO ``priority`` (threads started later inherit
    it). All of them, not the calling thread alone: the middleware's threads (Fast DDS's,
    started with the node, before configure) left at normal priority are what the real-time
    bus threads wait on when they publish and hand over the interpreter lock; on a loaded
    machine such a thread waits behind every other process, and the master with its bus
    threads stalls (a priority inversion: samples, SYNC and heartbeats stop for tenths of a
    second, the controller's encoder timeout and both heartbeat consumers trip). Raises
    OSError when refused (no CAP_SYS_NICE)."""
    param = os.sched_param(priority)
    for task in os.listdir("/proc/self/task"):
        try:
            os.sched_setscheduler(int(task), os.SCHED_FIFO, param)
        except ProcessLookupError:  # a thread that ended meanwhile
            pass


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class CanopenMasterNode(LifecycleNode):
    """Master of the CiA 402 drives of one CAN bus (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("canopen_master", **kwargs)
        self._lifecycle = DataclassParameters(self, LifecycleParams).value
        autostart = self._lifecycle.autostart
        self._settings = DataclassParameters(self, MasterSettings, deferred=not autostart)
        self._emulated = DataclassParameters(self, PmsmConfig, prefix="emulated.")
        self.declare_parameter("node_ids", [1], ParameterDescriptor(
            description="CANopen node ids of the drives (1 ... 127)", read_only=True))
        self.declare_parameter("joint_names", [""], ParameterDescriptor(
            description="joint name of each drive, in the order of node_ids (empty: joint<id>)",
            read_only=True))
        self.declare_parameter("eds_file", "", ParameterDescriptor(
            description="EDS of the drives (empty: the shipped CiA 402 EDS)", read_only=True))
        reject_undeclared(self)
        self._master: CanopenMaster | None = None
        self._emulation: Any = None
        self._encoder = JointState()
        self._encoder_pub = self.create_publisher(JointState, "encoder", LOOP_QOS,
                                                  qos_overriding_options=overridable())
        self._states_pub = self.create_publisher(DriveStates, "drive_states", LOOP_QOS)
        self.create_subscription(CurrentCommand, "iq_command", self._on_command, 10,
                                 qos_overriding_options=overridable())
        self.create_subscription(CurrentCommands, "iq_commands", self._on_commands, 10,
                                 qos_overriding_options=overridable())
        self.create_service(Trigger, "~/init", self._on_init)
        self.create_service(Trigger, "~/halt", self._on_halt)
        self.create_service(Trigger, "~/recover", self._on_recover)
        # test equipment of the emulated drives: "KIND" or "KIND:NODE_ID" (ptos_sim.canopen)
        self.create_subscription(String, "~/emulated_fault", self._on_emulated_fault, 10)
        self._diagnostics = DiagnosticsPublisher(
            self, f"{self.get_fully_qualified_name()}: CANopen master", "CANopen bus", self._status)
        self.create_timer(WATCH_PERIOD, self._on_watch, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._one_drive_warned = False
        self._last_sample_ns: int | None = None  # the stamp of the last encoder published
        if autostart:
            self.trigger_configure()
            self.trigger_activate()

    # --- lifecycle ---------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        log = self.get_logger()
        try:
            settings = self._settings.validate()
            specs = drive_specs(self.get_parameter("node_ids").value,
                                [n for n in self.get_parameter("joint_names").value if n])
        except ParameterError as err:
            log.error(f"lifecycle: configure failed, staying unconfigured: {err}")
            return _FAILURE
        if settings.realtime_priority:  # before the bus threads start: they inherit it
            try:
                realtime_process(settings.realtime_priority)
                log.info(f"SCHED_FIFO priority {settings.realtime_priority}")
            except (OSError, AttributeError) as err:
                log.warning(f"realtime_priority {settings.realtime_priority} refused ({err}): "
                            f"normal priority")
        eds = self.get_parameter("eds_file").value or str(EDS_PATH)
        master = CanopenMaster(settings, specs, eds, report=log.info, on_cycle=self._publish,
                               on_status=self._publish_states)
        try:
            master.connect()
            if settings.emulate:  # the drives join the master's network (its frames echoed)
                from ptos_sim.canopen.bus import EmulatedBus

                self._emulation = EmulatedBus(settings.can_interface, settings.can_channel,
                                              [s.node_id for s in specs],
                                              self._emulated.value).start(master.network)
                log.info(f"emulated CiA 402 drives {[s.node_id for s in specs]} on "
                         f"{settings.can_interface}:{settings.can_channel}")
            master.start()
        except (StartupError, OSError, ValueError) as err:
            log.error(f"lifecycle: configure failed, staying unconfigured: {err}")
            self._close(master)
            return _FAILURE
        self._master = master
        log.info(f"lifecycle: configured, {len(specs)} drive(s) on {settings.can_interface}:"
                 f"{settings.can_channel}, SYNC every {settings.T} s")
        return _SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        refusal = self._master.enable() if self._master is not None else "no bus"
        if refusal is not None:
            self.get_logger().error(f"lifecycle: activate refused, staying inactive: {refusal}")
            return _FAILURE
        self.get_logger().info("lifecycle: every drive OPERATION ENABLED")
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._master is not None:
            why = self._master.quick_stop()
            if why is not None:
                self.get_logger().warning(f"quick stop: {why}")
        self.get_logger().info("lifecycle: quick stop done, drives switched off")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close(self._master)
        self._master = None
        return _SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._master is not None and state.label == "active":
            self._master.quick_stop()
        self._close(self._master)
        self._master = None
        return _SUCCESS

    def _close(self, master: CanopenMaster | None) -> None:
        """The emulated drives leave the bus, then the master closes it."""
        try:
            if self._emulation is not None:
                self._emulation.stop()
        finally:
            self._emulation = None
            if master is not None and master.network.bus is not None:
                if master.started:
                    self.get_logger().info(summary(master))
                master.stop()

    def shutdown(self) -> None:
        """Drives off and the bus closed (SIGINT/SIGTERM); then what the master published
        (``encoder``, ``drive_states``) reaches every subscriber (a recorder) first, bounded
        by ``last_words_timeout`` [s]."""
        if self._master is not None:
            self.trigger_shutdown()
        timeout = self._lifecycle.last_words_timeout
        acked = wait_all_acked((self._encoder_pub, self._states_pub), timeout)
        self.get_logger().info(f"stopped: last encoder sample stamped {self._last_sample_ns} ns" + (
            "" if acked else f" (not yet acknowledged by every subscriber after {timeout} s)"))

    # --- the cycle: samples out, commands in -----------------------------------------------
    def _publish(self, cycle: Cycle) -> None:
        """One cycle as one JointState, stamped at its SYNC (python-can's reader thread)."""
        msg = self._encoder
        msg.header.stamp = _stamp(cycle.stamp_ns)
        samples = cycle.samples
        msg.name = list(samples)
        msg.position = [s.position for s in samples.values()]
        msg.effort = [s.effort for s in samples.values() if s.effort is not None]
        velocity = [s.velocity for s in samples.values() if s.velocity is not None]
        msg.velocity = velocity if len(velocity) == len(samples) else []
        if len(msg.effort) != len(samples):
            msg.effort = []
        self._encoder_pub.publish(msg)
        self._last_sample_ns = cycle.stamp_ns

    def _on_command(self, msg: CurrentCommand) -> None:
        master = self._master
        if master is None:
            return
        if len(master.specs) != 1:
            if not self._one_drive_warned:
                self._one_drive_warned = True
                self.get_logger().warning("iq_command is for a bus of one drive: use iq_commands "
                                          "(ptos_msgs/CurrentCommands) for several")
            return
        master.command({master.specs[0].joint: msg.iq}, _ns(msg.header.stamp))

    def _on_commands(self, msg: CurrentCommands) -> None:
        if self._master is not None:
            self._master.command(dict(zip(msg.joint_names, msg.iq)), _ns(msg.header.stamp))

    def _publish_states(self) -> None:
        master = self._master
        if master is None:
            return
        rows = drive_states(master)
        cycle = master.book.newest
        msg = DriveStates(joint_names=[r.joint for r in rows], node_ids=[r.node_id for r in rows],
                          statusword=[r.statusword for r in rows], state=[r.state for r in rows],
                          mode=[r.mode for r in rows], emcy_code=[r.emcy_code for r in rows],
                          emcy_name=[r.emcy_name for r in rows], fault=[r.fault for r in rows])
        msg.header.stamp = _stamp(cycle.stamp_ns) if cycle is not None else self.get_clock().now().to_msg()
        self._states_pub.publish(msg)

    # --- services, watch, diagnostics ----------------------------------------------------------
    def _answer(self, response: Trigger.Response, why: str | None, done: str) -> Trigger.Response:
        response.success = why is None
        response.message = done if why is None else why
        if why is None:  # one call site per severity (rclpy requires it)
            self.get_logger().info(done)
        else:
            self.get_logger().warning(why)
        return response

    def _on_init(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        master = self._master
        if master is None:
            return self._answer(response, "refused: unconfigured (no bus): configure first", "")
        if all(d.state == "OPERATION ENABLED" for d in master.drives.values()):
            return self._answer(response, "refused: every drive is OPERATION ENABLED already", "")
        return self._answer(response, master.enable(), "every drive OPERATION ENABLED")

    def _on_halt(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        master = self._master
        if master is None:
            return self._answer(response, "refused: unconfigured (no bus)", "")
        if not any(d.state in ("OPERATION ENABLED", "QUICK STOP ACTIVE") for d in master.drives.values()):
            return self._answer(response, "refused: no drive is enabled (nothing to halt)", "")
        return self._answer(response, master.quick_stop(), "quick stop done, drives switched off")

    def _on_recover(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        master = self._master
        if master is None:
            return self._answer(response, "refused: unconfigured (no bus)", "")
        return self._answer(response, master.recover(), "fault reset: drives back where they were")

    def _on_emulated_fault(self, msg: String) -> None:
        """Inject a fault into an emulated drive (``over_current``, ``encoder``, ``sto``,
        ``under_voltage``, ``disable``; ``clear``: its cause gone), ``KIND[:NODE_ID]``."""
        kind, _, node = msg.data.partition(":")
        emulation = self._emulation
        if emulation is None:
            self.get_logger().warning(f"emulated fault {msg.data!r} ignored: no emulated drives")
            return
        try:
            drive = emulation[int(node)] if node else emulation.drives[0]
            drive.clear() if kind == "clear" else drive.inject(kind)
        except (ValueError, StopIteration) as err:
            self.get_logger().warning(f"emulated fault {msg.data!r} refused: {err or 'no such drive'}")
            return
        self.get_logger().info(f"emulated fault {msg.data!r} injected into drive {drive.node_id}")

    def _on_watch(self) -> None:
        if self._master is not None:
            self._master.watch(time.time())

    def _status(self) -> Status:
        if self._master is None:
            from ptos_servo.diagnostics import WARN

            return Status(WARN, "unconfigured: no bus", ())
        return master_status(self._master, self._master.started)
