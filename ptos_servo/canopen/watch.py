"""The master's own checks, every few milliseconds (pure): heartbeats, SYNC, the bus.

A drive's heartbeat older than ``heartbeat_timeout`` latches its fault; no SYNC for
``sync_stall_periods`` periods, bus-off or error passive (where python-can's interface
reports its ``BusState``) latch a fault of the bus: every enabled drive quick-stops -- when
SYNC stalled by SDO, since a synchronous RPDO acts at a SYNC only.
"""

from __future__ import annotations

import math
from typing import Callable, Protocol

import can
import canopen
from canopen.sdo.exceptions import SdoError

from ptos_servo.canopen import profile as p
from ptos_servo.canopen.drive_view import Drive
from ptos_servo.canopen.faults import FaultLatch
from ptos_servo.canopen.settings import MasterSettings


class Master(Protocol):
    """What the checks use of :class:`~ptos_servo.canopen.master.CanopenMaster`."""

    settings: MasterSettings
    drives: dict[int, Drive]
    faults: FaultLatch
    network: canopen.Network
    last_sync: float | None
    report: Callable[[str], None]

    def _fault(self, drive: Drive, reason: str) -> None: ...
    def _send(self, drive: Drive, controlword: int, torque: int) -> None: ...
    def _heartbeat_age(self, drive: Drive, now: float) -> float: ...
    def _sync_stalled(self, now: float) -> bool: ...


class BusWatch:
    """The checks of one master (:meth:`check`, called by its ``watch``)."""

    def __init__(self, master: Master) -> None:
        self.master = master

    def check(self, now: float) -> None:
        """Heartbeats, SYNC, the bus state at wall time ``now`` [s]."""
        m = self.master
        for drive in m.drives.values():
            age = m._heartbeat_age(drive, now)
            if age > m.settings.heartbeat_timeout:
                m._fault(drive, f"{drive.spec}: heartbeat lost (none within "
                                f"{m.settings.heartbeat_timeout} s)")
        if m._sync_stalled(now) and not m.faults.bus:
            gap = math.inf if m.last_sync is None else now - m.last_sync
            self.bus_fault(f"SYNC stalled: none for {gap:.3f} s")
            self.quick_stop_by_sdo()  # a synchronous RPDO would act at a SYNC only
        state = getattr(m.network.bus, "state", can.BusState.ACTIVE)
        if state == can.BusState.ERROR:
            self.bus_fault("bus-off (CAN controller)")
        elif state == can.BusState.PASSIVE:
            self.bus_fault("CAN error passive")

    def quick_stop_by_sdo(self) -> None:
        """The quick stop controlword by SDO to every enabled drive (bounded by the SDO
        timeout; not from the bus reader's thread, which carries the answers)."""
        m = self.master
        for drive in m.drives.values():
            if drive.state != p.OPERATION_ENABLED:
                continue
            try:
                drive.node.sdo[p.CONTROLWORD].raw = p.CW["QUICK STOP ACTIVE"]
            except (SdoError, can.CanError) as err:
                m.report(f"{drive.spec}: quick stop by SDO failed ({err})")

    def bus_fault(self, reason: str) -> None:
        """A fault of the bus: every enabled drive quick-stops, none is handed on."""
        m = self.master
        if not m.faults.latch_bus(reason):
            return
        m.report(f"FAULT {reason}")
        for drive in m.drives.values():
            drive.resume = drive.wanted if drive.wanted == p.OPERATION_ENABLED else p.SWITCH_ON_DISABLED
            drive.wanted = p.QUICK_STOP_ACTIVE if drive.state == p.OPERATION_ENABLED else p.SWITCH_ON_DISABLED
            m._send(drive, p.CW["QUICK STOP ACTIVE"] if drive.wanted == p.QUICK_STOP_ACTIVE
                    else drive.controlword, 0)
