"""Playback schedule of a bag: when (wall time) to publish each message and each /clock tick.

With ``begin`` = first log_time + ``start_offset`` [ns], a message logged at ``log_time`` is due
``(log_time - begin) / rate`` after playback starts; ``rate`` scales time as ``ros2 bag play
--rate``. With ``clock_hz > 0`` clock ticks are interleaved every ``1 / clock_hz`` s of wall
time, carrying the bag time ``begin + rate * t`` (as ``ros2 bag play --clock``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Iterator

from ptos_servo.bag.reader import BagReader, RawMessage
from ptos_servo.validation import check_range


@dataclass(frozen=True)
class PlaybackEvent:
    """At ``at`` s after start: publish ``message`` (or, if None, a clock tick) at bag time."""

    at: float
    bag_time: int
    message: RawMessage | None = None


def playback_begin(reader: BagReader, start_offset: float = 0.0) -> int:
    """Bag time [ns] at which playback starts: first log_time + ``start_offset`` [s]."""
    return reader.start_time + int(start_offset * 1e9)


def playback_end(reader: BagReader, *, rate: float = 1.0, start_offset: float = 0.0) -> float:
    """When the bag's last message (of any topic) is due [s after start]; 0 if before it."""
    check_range("rate", rate, 0.0, low_open=True)
    return max(0.0, (reader.end_time - playback_begin(reader, start_offset)) / rate * 1e-9)


def playback_schedule(reader: BagReader, *, rate: float = 1.0,
                      topics: Iterable[str] | None = None, start_offset: float = 0.0,
                      clock_hz: float = 0.0) -> Iterator[PlaybackEvent]:
    """Events of one pass over the bag, in wall-time order (see the module docstring)."""
    check_range("rate", rate, 0.0, low_open=True)
    check_range("start_offset", start_offset, 0.0)
    check_range("clock_hz", clock_hz, 0.0)
    begin = playback_begin(reader, start_offset)
    period = 1.0 / clock_hz if clock_hz else math.inf
    tick = 0
    for message in reader.messages(topics=topics, start=begin):
        at = (message.log_time - begin) / rate * 1e-9
        while tick * period <= at:
            yield PlaybackEvent(tick * period, begin + int(tick * period * rate * 1e9))
            tick += 1
        yield PlaybackEvent(at, message.log_time, message)
