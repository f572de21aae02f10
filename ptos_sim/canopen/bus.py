"""Emulated drives on a bus of their own process side (pure): one python-canopen Network
(one python-can bus object, one notifier thread) for all of them, and one thread for their
own clocks (:class:`~ptos_sim.canopen.drive.DriveWatch`).

With python-can's ``virtual`` interface the master's bus and this one are two ends of the
same in-process channel, so the master in this process talks to its drives as over a
wire; any other interface (``slcan``, ``socketcan``) puts them on that bus.
"""

from __future__ import annotations

from typing import Sequence

import canopen

from ptos_servo.canopen.master import NOTIFIER_CYCLE
from ptos_sim.canopen.drive import DEFAULT_RATED_TORQUE, DriveWatch, EmulatedDrive
from ptos_sim.params import PmsmConfig


class EmulatedBus:
    """Emulated drives ``node_ids`` on ``interface`` / ``channel``.

    Args:
        config: every drive's PMSM (one plant each).
        watch_interval: period of the drives' own checks [s] (0: no thread; the caller
            calls :meth:`~ptos_sim.canopen.drive.EmulatedDrive.watch`).
    """

    def __init__(self, interface: str, channel: str, node_ids: Sequence[int],
                 config: PmsmConfig | None = None, *, rated_torque: float = DEFAULT_RATED_TORQUE,
                 watch_interval: float = 0.002, **bus_options) -> None:
        self.interface, self.channel = interface, channel
        self.bus_options = bus_options
        self.drives = [EmulatedDrive(i, config, rated_torque=rated_torque) for i in node_ids]
        self.network = canopen.Network()
        self.network.NOTIFIER_CYCLE = NOTIFIER_CYCLE
        self._watch = DriveWatch(self.drives, watch_interval) if watch_interval else None

    def __getitem__(self, node_id: int) -> EmulatedDrive:
        return next(d for d in self.drives if d.node_id == node_id)

    def start(self) -> "EmulatedBus":
        """Connect, boot every drive (boot-up, PRE-OPERATIONAL), start their clocks."""
        self.network.connect(interface=self.interface, channel=self.channel, **self.bus_options)
        for drive in self.drives:
            drive.attach(self.network)
        if self._watch is not None:
            self._watch.start()
        return self

    def stop(self) -> None:
        if self._watch is not None:
            self._watch.stop()
        for drive in self.drives:
            drive.detach()
        self.network.disconnect()
