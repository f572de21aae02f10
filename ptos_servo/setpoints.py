"""Set-point schedules: one target, a sequence, or the paper's square waves (pure).

A schedule is a list of ``(t, r)`` events -- publish target r [rad] at time t [s] after the
start -- and an end time [s] (when the last target has been held long enough).
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

from ptos_servo.errors import ParameterError
from ptos_servo.validation import check_range


class Schedule(NamedTuple):
    events: list[tuple[float, float]]  # (time after start [s], target [rad])
    end: float  # [s]


def _finite(name: str, value: float) -> float:
    return float(check_range(name, value))


def _positive(name: str, value: float) -> float:
    return float(check_range(name, value, 0.0, low_open=True))


def sequence(targets: Sequence[float], hold: float) -> Schedule:
    """Each target [rad] in turn, each held ``hold`` [s]."""
    if not targets:
        raise ParameterError("a sequence needs at least one target")
    hold = _positive("hold", hold)
    events = [(i * hold, _finite("target", r)) for i, r in enumerate(targets)]
    return Schedule(events, len(events) * hold)


def square(amplitude: float, period: float, cycles: int, offset: float = 0.0) -> Schedule:
    """A square wave: offset + amplitude for period/2, then offset for period/2, ``cycles`` times."""
    if isinstance(cycles, bool) or int(cycles) != cycles or cycles < 1:
        raise ParameterError(f"cycles = {cycles!r} must be a positive integer")
    high = _finite("offset", offset) + _finite("amplitude", amplitude)
    return sequence([high, offset] * int(cycles), _positive("period", period) / 2.0)
