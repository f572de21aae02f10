"""The CAN bus load of the CANopen cycle: bits per SYNC period and how many drives fit (pure).

A classical CAN data frame with an 11-bit identifier and n data bytes (ISO 11898-1) is

    SOF 1 + identifier 11 + RTR 1 + IDE 1 + r0 1 + DLC 4 + data 8 n + CRC 15     (34 + 8 n)
    + CRC delimiter 1 + ACK slot 1 + ACK delimiter 1 + EOF 7 + intermission 3    (13)

= 47 + 8 n bits on the wire without stuffing. The transmitter inserts a complementary bit
after five equal bits in the first 34 + 8 n bits; the worst case (after the first five, a
stuff bit every four) adds floor((34 + 8 n - 1) / 4) bits (Davis, Burns, Bril, Lukkien,
Real-Time Systems 35 (2007), eq. 1): 55 bits for a SYNC (n = 0), 135 for 8 bytes.

One cycle of the master (:mod:`ptos_servo.canopen.startup`'s mapping) carries: the SYNC
(no counter, 0 bytes), per drive its TPDOs (TPDO1: 0x6041 + 0x6064 + 0x6077 = 8 bytes;
TPDO2 with ``map_velocity``: 0x606C + 0x6061 = 5 bytes) and its RPDO (0x6040 + 0x6071 =
4 bytes), the lengths read from the drives' object dictionary; and, spread over the cycles,
each drive's and the master's heartbeat (1 byte every ``heartbeat_period``). EMCY and SDO
frames are events, not counted. The load is the bits per period over bitrate x T; the
largest N is the most drives whose worst-case cycle fits in one period (the frames of a
cycle must all pass between two SYNCs: the RPDOs answering one SYNC must be there before the
next one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from ptos_servo.canopen.settings import MasterSettings
from ptos_servo.canopen.startup import RPDO_OBJECTS, tpdo_objects

#: bits of a frame outside the stuffed part, and of the stuffed part without data
FIXED_BITS, STUFFED_HEADER_BITS = 13, 34


def frame_bits(data_bytes: int, stuffing: bool = True) -> int:
    """Bits on the wire of one classical CAN frame with an 11-bit identifier and
    ``data_bytes`` (0 ... 8) data bytes, with the worst-case stuff bits or none."""
    if not 0 <= data_bytes <= 8:
        raise ValueError(f"data_bytes = {data_bytes}: a classical CAN frame has 0 ... 8")
    stuffed = STUFFED_HEADER_BITS + 8 * data_bytes
    extra = (stuffed - 1) // 4 if stuffing else 0
    return stuffed + FIXED_BITS + extra


@dataclass(frozen=True)
class CycleLoad:
    """The frames and bits of one SYNC period for ``drives`` drives."""

    drives: int
    frames: float  # per period (heartbeats as their share) [1]
    bits_nominal: float  # without stuff bits [bit]
    bits_worst: float  # with the worst-case stuff bits [bit]
    period: float  # T [s]
    bitrate: int  # [bit/s]

    @property
    def load_worst(self) -> float:
        """Worst-case share of the period the bus is busy [1]."""
        return self.bits_worst / (self.bitrate * self.period)

    @property
    def load_nominal(self) -> float:
        return self.bits_nominal / (self.bitrate * self.period)


def pdo_bytes(settings: MasterSettings, object_bits: Callable[[int], int]) -> tuple[list[int], int]:
    """([TPDO1 bytes, TPDO2 bytes ...], RPDO bytes) of the master's mapping; ``object_bits``:
    an object's length in bits by index (the drives' object dictionary)."""
    tpdos = [sum(object_bits(i) for i in objs) // 8 for objs in tpdo_objects(settings)]
    return tpdos, sum(object_bits(i) for i in RPDO_OBJECTS) // 8


def cycle_load(drives: int, settings: MasterSettings, object_bits: Callable[[int], int]) -> CycleLoad:
    """:class:`CycleLoad` of ``drives`` drives with the master's ``settings`` (T, bitrate,
    mapping, heartbeat period)."""
    tpdos, rpdo = pdo_bytes(settings, object_bits)
    per_drive = [*tpdos, rpdo]
    heartbeats = (drives + 1) * settings.T / settings.heartbeat_period  # frames per period
    frames = 1 + drives * len(per_drive) + heartbeats
    nominal = frame_bits(0, False) + drives * sum(frame_bits(n, False) for n in per_drive) \
        + heartbeats * frame_bits(1, False)
    worst = frame_bits(0) + drives * sum(frame_bits(n) for n in per_drive) \
        + heartbeats * frame_bits(1)
    return CycleLoad(drives, frames, nominal, worst, settings.T, settings.bitrate)


def largest_fit(settings: MasterSettings, object_bits: Callable[[int], int],
                budget: float = 1.0) -> int:
    """The most drives whose worst-case cycle takes at most ``budget`` of the period."""
    one = cycle_load(1, settings, object_bits)
    two = cycle_load(2, settings, object_bits)
    per_drive = two.bits_worst - one.bits_worst
    base = one.bits_worst - per_drive
    return max(0, math.floor((budget * settings.bitrate * settings.T - base) / per_drive))
