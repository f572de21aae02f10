"""The master's view of one drive (pure): its node, units, wanted state, last sample."""

from __future__ import annotations

import math
import threading

import canopen

from ptos_servo.canopen import profile as p
from ptos_servo.canopen.settings import DriveSpec
from ptos_servo.canopen.startup import DriveSetup
from ptos_servo.canopen.units import TorqueSetpoints


class Drive:
    """The master's view of one drive: its node, units, wanted state and last sample."""

    def __init__(self, spec: DriveSpec, node: canopen.RemoteNode) -> None:
        self.spec = spec
        self.node = node
        self.setup: DriveSetup | None = None
        self.setpoints: TorqueSetpoints | None = None
        self.wanted = p.SWITCH_ON_DISABLED
        self.resume = p.SWITCH_ON_DISABLED  # where a recover goes back to
        self.statusword: int | None = None
        self.state = "UNKNOWN"
        self.was_enabled = False
        self.controlword = 0
        self.torque = 0            # 0x6071 last sent [per mille]
        self.commanded_at = -math.inf  # wall time of the last command [s]
        self.reset_pending = False
        self.recovering = False
        self.emcy_code = 0
        self.mode = 0
        self.tpdos = 0             # TPDOs handled (state updated, cycle handed on)
        self.lock = threading.Lock()

    @property
    def rpdo(self):
        return self.node.rpdo[1]
