"""Emulated drives on a bus (pure): one python-canopen Network (one python-can bus object,
one reader thread) for all of them, and one thread for their own clocks
(:class:`~ptos_sim.canopen.drive.DriveWatch`).

Two ways to join: :meth:`EmulatedBus.start` opens a bus of their own on ``interface`` /
``channel`` (another process's drives on ``slcan``, or a second end of a ``virtual``
channel); :meth:`EmulatedBus.start` with ``network`` joins the master's own network object,
whose frames are echoed back to it (``receive_own_messages``), so master and drives talk
through CAN frames read by one reader thread: in one process the cheapest emulation, with
no thread hand-off between a SYNC and the drive's answer.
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
        wall_time: the motors follow the SYNCs' instants (False: T per SYNC).
    """

    def __init__(self, interface: str, channel: str, node_ids: Sequence[int],
                 config: PmsmConfig | None = None, *, rated_torque: float = DEFAULT_RATED_TORQUE,
                 watch_interval: float = 0.002, wall_time: bool = True, **bus_options) -> None:
        self.interface, self.channel = interface, channel
        self.bus_options = bus_options
        self.drives = [EmulatedDrive(i, config, rated_torque=rated_torque, wall_time=wall_time)
                       for i in node_ids]
        self.network = canopen.Network()
        self.network.NOTIFIER_CYCLE = NOTIFIER_CYCLE
        self._own = True  # the network is this bus's own (closed by stop)
        self._watch = DriveWatch(self.drives, watch_interval) if watch_interval else None

    def __getitem__(self, node_id: int) -> EmulatedDrive:
        return next(d for d in self.drives if d.node_id == node_id)

    def start(self, network: canopen.Network | None = None) -> "EmulatedBus":
        """Connect (or join ``network``, connected, its frames echoed), boot every drive
        (boot-up, PRE-OPERATIONAL), start their clocks."""
        if network is None:
            self.network.connect(interface=self.interface, channel=self.channel, **self.bus_options)
        else:
            self.network, self._own = network, False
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
        if self._own:
            self.network.disconnect()
