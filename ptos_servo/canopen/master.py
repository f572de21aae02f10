"""The CANopen master of one bus of CiA 402 drives in CST mode (pure: no rclpy).

:class:`CanopenMaster` owns a python-canopen ``Network`` (python-can bus, own frames
echoed so the master sees its SYNC's instant), one ``RemoteNode`` per drive (object
dictionary ``eds``), the SYNC producer (:class:`~ptos_servo.canopen.sync_clock.SyncClock`:
python-canopen's, on SocketCAN the kernel's broadcast manager) and the master's heartbeat (python-canopen's
``NmtSlave`` producer, watched by the drives' 0x1016). What it does:

* :meth:`start` -- connect, each drive's start-up (:func:`~ptos_servo.canopen.startup.start_up`),
  heartbeat and SYNC on, NMT OPERATIONAL, the first TPDO of each drive awaited (bounded);
* each SYNC (``_on_sync``, in python-can's notifier thread) opens a cycle, each drive's TPDO
  adds its sample; a complete cycle goes to ``on_cycle`` (the node publishes it as one
  JointState, stamped at the SYNC); see :mod:`~ptos_servo.canopen.cycle`;
* :meth:`command` -- i_q [A] per joint (finite, clamped to ``current_limit``) -> 0x6071, sent
  at once as the drive's RPDO (it acts at the next SYNC); a drive without a command for
  ``command_timeout`` is sent 0;
* the CiA 402 state machine of each drive towards its wanted state (:meth:`enable`: OPERATION
  ENABLED; :meth:`quick_stop`: QUICK STOP ACTIVE, then SWITCH ON DISABLED), one controlword a
  TPDO (python-canopen's transition table, :func:`~ptos_servo.canopen.profile.next_command`);
  :meth:`recover`: fault reset (controlword bit 7), then back to where it was;
* faults (:class:`~ptos_servo.canopen.faults.FaultLatch`): the statusword's fault bit, EMCY
  (decoded by name), heartbeat lost, TPDO missing, SYNC stalled, bus-off / error passive or
  a send refused, a drive leaving OPERATION ENABLED by itself. A faulted drive gets 0 torque
  and is left out of the cycles handed on (its controller's encoder timeout latches too).
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path
from typing import Callable, Mapping, Sequence

import can
import canopen
from canopen.emcy import EmcyError
from canopen.nmt import NMT_COMMANDS, NmtSlave
from canopen.pdo import PdoMap

from ptos_servo.canopen import profile as p
from ptos_servo.canopen.cycle import Cycle, CycleBook, JointSample
from ptos_servo.canopen.faults import FaultLatch
from ptos_servo.canopen.settings import DriveSpec, MasterSettings
from ptos_servo.canopen.drive_view import Drive
from ptos_servo.canopen.sync_clock import SyncClock
from ptos_servo.canopen.watch import BusWatch
from ptos_servo.canopen.startup import StartupError, maps, start_up
from ptos_servo.canopen.units import DriveUnits, TorqueSetpoints


#: longest wait of the bus reader for a frame [s] (bounds how long closing the bus takes)
NOTIFIER_CYCLE = 0.1


class CanopenMaster:
    """The bus master (module docstring).

    Args:
        settings: the master's parameters.
        drives: the drives on the bus.
        eds: the object dictionary of the drives (the shipped CiA 402 EDS by default).
        report: one line per start-up step and per event (the node's logger).
        on_cycle: a complete (or, at the next SYNC, partial) cycle, faulted drives left out.
        on_status: called when a drive's state, mode or EMCY changed, and every
            ``status_every`` SYNCs.
        clock: wall time [s] (the stamps of python-can's frames are on it).
    """

    def __init__(self, settings: MasterSettings, drives: Sequence[DriveSpec], eds: str | Path,
                 report: Callable[[str], None] = print,
                 on_cycle: Callable[[Cycle], None] = lambda c: None,
                 on_status: Callable[[], None] = lambda: None,
                 clock: Callable[[], float] = time.time) -> None:
        self.settings = settings
        self.specs = list(drives)
        self.eds = str(eds)
        self.report, self.on_cycle, self.on_status, self.clock = report, on_cycle, on_status, clock
        self.network = canopen.Network()
        self.network.NOTIFIER_CYCLE = NOTIFIER_CYCLE
        self.drives: dict[int, Drive] = {}
        self.by_joint: dict[str, Drive] = {}
        self.book = CycleBook([d.joint for d in self.specs], 2 if settings.map_velocity else 1)
        self.faults = FaultLatch()
        self.lock = threading.Lock()
        self.last_sync: float | None = None
        self.started = False
        self.clamped = 0
        self.refused = 0
        self._heartbeat: NmtSlave | None = None
        self.sync = SyncClock(self.network, settings.T, settings.can_interface)
        self.watcher = BusWatch(self)

    # --- start-up and shut-down --------------------------------------------------------------
    def connect(self) -> None:
        """Open the bus (own frames echoed: the SYNC's instant is the echo's stamp)."""
        s = self.settings
        self.network.connect(interface=s.can_interface, channel=s.can_channel, bitrate=s.bitrate,
                             receive_own_messages=True)
        self.network.subscribe(0x80, self._on_sync)
        for spec in self.specs:
            node = self.network.add_node(spec.node_id, self.eds)
            drive = Drive(spec, node)
            self.drives[spec.node_id] = drive
            self.by_joint[spec.joint] = drive
            node.emcy.add_callback(self._emcy_callback(drive))

    def start(self) -> None:
        """Connect (unless :meth:`connect` was called), bring every drive up, start heartbeat and SYNC, NMT OPERATIONAL, wait for
        the first TPDO of each; raises :class:`StartupError` (one line) on the first that fails."""
        s = self.settings
        if not self.drives:
            self.connect()
        for drive in self.drives.values():
            drive.setup = start_up(drive.node, drive.spec, s, self.report)
            drive.setpoints = TorqueSetpoints(drive.setup.units)
            drive.mode = drive.setup.mode
            for number, pdo in maps(drive.node.tpdo).items():
                if pdo.enabled:
                    pdo.add_callback(self._tpdo_callback(drive, number))
        heartbeat = NmtSlave(s.master_node_id, None)
        heartbeat.network = self.network
        heartbeat.send_command(NMT_COMMANDS["OPERATIONAL"])
        heartbeat.start_heartbeat(round(s.heartbeat_period * 1000))
        self._heartbeat = heartbeat
        if s.produce_sync:
            self.sync.start()
        self.report(f"SYNC every {s.T} s ({'this master' if s.produce_sync else 'a drive'}); "
                    f"heartbeat every {s.heartbeat_period} s as node {s.master_node_id}")
        for drive in self.drives.values():
            self.report(f"{drive.spec}: NMT operational")
            drive.node.nmt.state = "OPERATIONAL"
        deadline = time.monotonic() + s.step_timeout
        for drive in self.drives.values():
            while drive.tpdos == 0:
                if time.monotonic() > deadline:
                    raise StartupError(f"{drive.spec}: no TPDO within {s.step_timeout} s of NMT "
                                       f"operational; not enabled, no motion")
                time.sleep(0.005)
            self.report(f"{drive.spec}: first TPDO, state {drive.state}")
        with self.lock:
            self.book.restart()
        self.started = True

    def stop_heartbeat(self) -> None:
        """The master's heartbeat off (the drives' consumers then react)."""
        if self._heartbeat is not None:
            self._heartbeat.stop_heartbeat()

    def stop(self) -> None:
        """Torque off, SYNC and heartbeat off, drives to NMT PRE-OPERATIONAL, bus closed."""
        for drive in self.drives.values():
            drive.wanted = p.SWITCH_ON_DISABLED
            self._send(drive, p.CW["DISABLE VOLTAGE"], 0)
        self.sync.stop()
        if self._heartbeat is not None:
            self._heartbeat.stop_heartbeat()
        for drive in self.drives.values():
            try:
                drive.node.nmt.state = "PRE-OPERATIONAL"
            except can.CanError:
                pass
        self.started = False
        self.network.disconnect()

    # --- the state machine ---------------------------------------------------------------------
    def enable(self, timeout: float | None = None) -> str | None:
        """Every drive to OPERATION ENABLED; None when there, else why not (one line)."""
        refusal = self.faults.describe()
        if refusal:
            return f"refused: fault latched: {refusal}"
        for drive in self.drives.values():
            drive.wanted = p.OPERATION_ENABLED
        why = self._wait(lambda d: d.state == p.OPERATION_ENABLED, "OPERATION ENABLED", timeout)
        latched = self.faults.describe()
        return f"{why}; fault latched meanwhile: {latched}" if why is not None and latched else why

    def quick_stop(self, timeout: float | None = None) -> str | None:
        """Quick stop every enabled drive (it brakes to rest), then SWITCH ON DISABLED; None
        when all are there, else why not."""
        for drive in self.drives.values():
            if drive.state in (p.OPERATION_ENABLED, p.QUICK_STOP_ACTIVE):
                drive.wanted = p.QUICK_STOP_ACTIVE
            elif drive.wanted == p.OPERATION_ENABLED:
                drive.wanted = p.SWITCH_ON_DISABLED
        return self._wait(lambda d: d.state in (p.SWITCH_ON_DISABLED, p.FAULT), "SWITCH ON DISABLED",
                          timeout)

    def recover(self, timeout: float | None = None) -> str | None:
        """Fault reset of every faulted drive, then back to where it was; None when done,
        else why not."""
        faulted = [d for d in self.drives.values()
                   if d.state in (p.FAULT, p.FAULT_REACTION_ACTIVE) or self.faults.of(d.spec.node_id)]
        if not faulted and not self.faults.bus:
            return "refused: no fault to recover from"
        lost = [d for d in faulted if self._heartbeat_age(d, self.clock()) > self.settings.heartbeat_timeout]
        if lost:
            return f"refused: {lost[0].spec} does not answer (heartbeat lost)"
        if self.faults.bus and self._sync_stalled(self.clock()):
            return f"refused: {self.faults.bus} (the bus still fails)"
        if self.faults.bus:  # every drive was stopped
            faulted = list(self.drives.values())
        self.faults.clear_bus()
        for drive in faulted:
            drive.recovering = True
            drive.reset_pending = drive.state in (p.FAULT, p.FAULT_REACTION_ACTIVE)
            drive.wanted = drive.resume
            self.faults.clear(drive.spec.node_id)
        why = self._wait(lambda d: d.state == d.wanted, "its state before the fault", timeout, faulted)
        for drive in faulted:
            drive.recovering = False
            if why is not None and drive.state in (p.FAULT, p.FAULT_REACTION_ACTIVE):
                self.faults.latch(drive.spec.node_id, f"{drive.spec}: fault reset refused (the cause persists)")
        return why

    def _wait(self, done: Callable[[Drive], bool], what: str, timeout: float | None,
              drives: Sequence[Drive] | None = None) -> str | None:
        deadline = time.monotonic() + (self.settings.step_timeout if timeout is None else timeout)
        pending = list(self.drives.values() if drives is None else drives)
        while True:
            pending = [d for d in pending if not done(d)]
            if not pending:
                return None
            if time.monotonic() > deadline:
                d = pending[0]
                return f"{d.spec}: not {what} within the bound, state {d.state}"
            time.sleep(0.002)

    # --- the cycle -------------------------------------------------------------------------------
    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        now = self.clock()
        with self.lock:
            self.last_sync = now
            partial = self.book.sync(round(timestamp * 1e9))
            missing = [j for j, n in self.book.missing_run.items()
                       if n >= self.settings.tpdo_missing_limit]
        if partial is not None:
            self._hand_on(partial)
        for joint in missing:
            drive = self.by_joint[joint]
            self._fault(drive, f"{drive.spec}: TPDO missing ({self.settings.tpdo_missing_limit} "
                               f"SYNCs in a row without one)")
        for drive in self.drives.values():
            if drive.torque and now - drive.commanded_at > self.settings.command_timeout:
                self._send(drive, drive.controlword, 0)
        if self.book.cycles % self.settings.status_every == 0:
            self.on_status()

    def _tpdo_callback(self, drive: Drive, number: int) -> Callable[[PdoMap], None]:
        return lambda pdo: self._on_tpdo(drive, number, pdo)

    def _on_tpdo(self, drive: Drive, number: int, pdo: PdoMap) -> None:
        if drive.setup is None:
            return
        values = {var.index: int(var.raw) for var in pdo}
        try:
            self._take_tpdo(drive, number, drive.setup.units, values)
        finally:
            drive.tpdos += 1  # counted once handled: its state, its cycle handed on

    def _take_tpdo(self, drive: Drive, number: int, units: DriveUnits, values: dict[int, int]) -> None:
        if number == 1:
            sample = JointSample(units.position(values[p.POSITION_ACTUAL]), values[p.STATUSWORD],
                                 effort=units.effort(values[p.TORQUE_ACTUAL]))
            self._statusword(drive, values[p.STATUSWORD])
        else:
            sample = JointSample(math.nan, drive.statusword or 0,
                                 velocity=units.velocity(values[p.VELOCITY_ACTUAL]),
                                 mode=values[p.MODES_DISPLAY])
            if values[p.MODES_DISPLAY] != drive.mode:
                drive.mode = values[p.MODES_DISPLAY]
                self.on_status()
        with self.lock:
            cycle = self.book.sample(drive.spec.joint, sample, merge=number > 1)
        if cycle is not None:
            self._hand_on(cycle)

    def _hand_on(self, cycle: Cycle) -> None:
        """A cycle to ``on_cycle`` without the faulted drives' samples."""
        faulted = {d.spec.joint for d in self.drives.values() if self.faults.of(d.spec.node_id)}
        if self.faults.bus:
            return
        if faulted:
            cycle = Cycle(cycle.index, cycle.stamp_ns,
                          {j: s for j, s in cycle.samples.items() if j not in faulted}, True)
        if cycle.samples:
            self.on_cycle(cycle)

    def _statusword(self, drive: Drive, statusword: int) -> None:
        """A drive's statusword: fault checks and the next controlword towards its wanted state."""
        state = p.state_of(statusword)
        changed = state != drive.state
        drive.statusword, drive.state = statusword, state
        faulted = state in (p.FAULT, p.FAULT_REACTION_ACTIVE) or statusword & p.SW_FAULT
        if faulted and drive.reset_pending and state == p.FAULT:
            if drive.controlword & p.CW_FAULT_RESET:  # a rising edge needs bit 7 low first
                self._send(drive, p.CW["DISABLE VOLTAGE"], 0)
            else:
                drive.reset_pending = False
                self._send(drive, p.CW_FAULT_RESET, 0)
            return
        if faulted and not drive.recovering:
            self._fault(drive, f"{drive.spec}: fault bit set (statusword 0x{statusword:04X}, {state})")
        elif (drive.wanted == p.OPERATION_ENABLED and drive.was_enabled
              and state != p.OPERATION_ENABLED and not drive.recovering):
            self._fault(drive, f"{drive.spec}: left OPERATION ENABLED by itself, now {state}")
        if drive.wanted == p.QUICK_STOP_ACTIVE and state == p.SWITCH_ON_DISABLED:
            drive.wanted = p.SWITCH_ON_DISABLED
        if state == p.OPERATION_ENABLED:
            drive.was_enabled = True
        elif drive.wanted != p.OPERATION_ENABLED:
            drive.was_enabled = False
        command = p.next_command(state, drive.wanted)
        if command is not None and not faulted:
            self._send(drive, command, 0)
        if changed:
            self.report(f"{drive.spec}: {state}")
            self.on_status()

    # --- commands --------------------------------------------------------------------------------
    def command(self, currents: Mapping[str, float], stamp_ns: int) -> str:
        """i_q [A] per joint answering the sample ``stamp_ns``: each to its drive's RPDO;
        returns the pairing (``on_time`` / ``late`` / ``unknown``)."""
        with self.lock:
            pairing = self.book.command(stamp_ns)
        now = self.clock()
        limit = self.settings.current_limit
        for joint, iq in currents.items():
            drive = self.by_joint.get(joint)
            if drive is None or drive.setpoints is None:
                continue
            if not math.isfinite(iq):
                self.refused += 1
                continue
            if abs(iq) > limit:
                self.clamped += 1
                iq = math.copysign(limit, iq)
            drive.commanded_at = now
            if drive.state == p.OPERATION_ENABLED and not self.faults.of(drive.spec.node_id):
                self._send(drive, drive.controlword, drive.setpoints(iq))
        return pairing

    def _send(self, drive: Drive, controlword: int, torque: int) -> None:
        """The drive's RPDO with ``controlword`` and target torque ``torque`` [per mille]."""
        with drive.lock:
            if drive.setup is None:
                return
            rpdo = drive.rpdo
            rpdo[p.CONTROLWORD].raw = controlword
            rpdo[p.TARGET_TORQUE].raw = torque
            drive.controlword, drive.torque = controlword, torque
            try:
                rpdo.transmit()
            except can.CanError as err:
                if self.faults.latch_bus(f"bus: a frame could not be sent ({err})"):
                    self.report(f"FAULT {self.faults.bus}")

    # --- faults ----------------------------------------------------------------------------------
    def _emcy_callback(self, drive: Drive) -> Callable[[EmcyError], None]:
        return lambda err: self._on_emcy(drive, err.code, err.register)

    def _on_emcy(self, drive: Drive, code: int, register: int) -> None:
        if code & 0xFF00 == 0:  # error reset
            drive.emcy_code = 0
            self.on_status()
            return
        drive.emcy_code = code
        self._fault(drive, f"{drive.spec}: {p.describe_emcy(code)}, error register 0x{register:02X}")
        self.on_status()

    def _fault(self, drive: Drive, reason: str) -> None:
        if drive.recovering:
            return
        if not self.faults.of(drive.spec.node_id):  # the first: where a recover goes back to
            drive.resume = drive.wanted if drive.wanted == p.OPERATION_ENABLED else p.SWITCH_ON_DISABLED
        if self.faults.latch(drive.spec.node_id, reason):
            self.report(f"FAULT {reason}")
        # an enabled drive brakes to rest by its quick stop; any other stays off
        braking = drive.state in (p.OPERATION_ENABLED, p.QUICK_STOP_ACTIVE)
        drive.wanted = p.QUICK_STOP_ACTIVE if braking else p.SWITCH_ON_DISABLED
        if drive.torque:
            self._send(drive, drive.controlword, 0)

    def _heartbeat_age(self, drive: Drive, now: float) -> float:
        stamp = drive.node.nmt.timestamp
        return math.inf if stamp is None else now - stamp

    def _sync_stalled(self, now: float) -> bool:
        limit = self.settings.sync_stall_periods * self.settings.T
        return self.last_sync is None or now - self.last_sync > limit

    def watch(self, now: float | None = None) -> None:
        """The master's own checks (every few ms): :class:`~ptos_servo.canopen.watch.BusWatch`."""
        if self.started:
            self.watcher.check(self.clock() if now is None else now)
