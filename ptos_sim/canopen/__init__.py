"""An emulated CiA 402 servo drive around the project's PMSM (pure, no rclpy).

:mod:`~ptos_sim.canopen.device` is the drive's CiA 402 state machine;
:mod:`~ptos_sim.canopen.drive` the drive itself: a python-canopen ``LocalNode`` with the
object dictionary of ``cia402_drive.eds`` (:data:`EDS_PATH`, shipped with the package),
stepped by the bus's SYNC.
"""

from __future__ import annotations

from pathlib import Path

#: The object dictionary of the emulated drive (also a description of what a real drive
#: needs for ptos_servo's master).
EDS_PATH = Path(__file__).with_name("cia402_drive.eds")
