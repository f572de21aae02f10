"""What a drive does with an incoming current reference i_q* [A] before its current loop (pure).

A servo drive never passes its fieldbus reference straight to the current loop:

* a non-finite reference (NaN, ±inf) is a corrupt frame: it is **ignored** -- the drive
  keeps the last valid reference, and its command watchdog keeps counting from the last
  valid one (:class:`~ptos_sim.stepping.CommandHold`), so a stream of NaN ends in 0 A after
  ``command_timeout`` exactly as silence does. (Setting 0 A at once would turn one bad
  frame into a torque dip; holding it forever would let a broken controller keep a stale
  current.)
* a finite reference is clamped to the drive's peak current,
  i_q* ← min(max(i_q*, −I_max), I_max), I_max = ``current_limit`` [A]: the current a drive
  makes is never more than its power stage is rated for, whatever the controller asks.

Each refusal and each clamp is told in a log line, at most one per burst
(:class:`BurstLog`): a controller that saturates for a whole move, or a flood of bad frames,
gives one line, not one per message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ptos_servo.validation import check_range

#: A burst of clamped or refused commands ends after this long without one [s].
BURST_QUIET = 1.0
#: Within a burst that goes on, a further line (with the count) at most this often [s].
BURST_REPEAT = 10.0


class BurstLog:
    """One log line per burst of events: the first event after ``quiet`` seconds without
    any opens a line; within a burst a further line is due at most every ``repeat`` s.

    Args:
        quiet: gap [s] that ends a burst.
        repeat: least time [s] between two lines of one long burst.
    """

    def __init__(self, quiet: float = BURST_QUIET, repeat: float = BURST_REPEAT) -> None:
        self.quiet = check_range("quiet", quiet, 0.0)
        self.repeat = check_range("repeat", repeat, 0.0, low_open=True)
        self._last_event: float | None = None
        self._last_line = -math.inf
        self._unlogged = 0

    def event(self, now: float) -> int | None:
        """Count an event at ``now`` [s]. Returns None when it is not to be logged, else
        the number of earlier events that were not logged (0 for a lone event)."""
        new_burst = self._last_event is None or now - self._last_event >= self.quiet
        self._last_event = now
        if new_burst or now - self._last_line >= self.repeat:
            unlogged, self._unlogged, self._last_line = self._unlogged, 0, now
            return unlogged
        self._unlogged += 1
        return None


@dataclass(frozen=True)
class Intake:
    """The outcome of one received reference.

    Attributes:
        iq: the reference the drive takes [A] (clamped), or None (refused: non-finite).
        note: a warning to log, or None (nothing to say, or suppressed in a burst).
    """

    iq: float | None
    note: str | None = None


def _paced(log: BurstLog, now: float, text: str) -> str | None:
    """``text`` when ``log`` lets an event at ``now`` [s] be told, with the count of the
    ones it kept silent; None when it is one of a burst's silent ones."""
    unlogged = log.event(now)
    if unlogged is None:
        return None
    return text + (f" ({unlogged} more since the last such line)" if unlogged else "")


class CurrentLimit:
    """The drive's reference stage: refuses non-finite i_q*, clamps the rest to ±limit.

    Args:
        limit: the drive's peak current I_max [A] (``current_limit``), > 0.

    Attributes:
        clamped: commands clamped so far.
        rejected: non-finite commands refused so far.
    """

    def __init__(self, limit: float) -> None:
        self.limit = check_range("current_limit", limit, 0.0, low_open=True)
        self.clamped = 0
        self.rejected = 0
        self._clamp_log = BurstLog()
        self._reject_log = BurstLog()

    def take(self, iq: float, now: float) -> Intake:
        """The reference received at ``now`` [s] (times only pace the log lines)."""
        if not math.isfinite(iq):
            self.rejected += 1
            return Intake(None, _paced(self._reject_log, now, (
                f"i_q* = {iq} A is not finite: ignored, the last valid reference stays "
                "(0 A after command_timeout)")))
        limited = min(max(float(iq), -self.limit), self.limit)
        if limited == iq:
            return Intake(limited)
        self.clamped += 1
        return Intake(limited, _paced(self._clamp_log, now, (
            f"i_q* = {iq:g} A exceeds current_limit = {self.limit:g} A: clamped to {limited:+g} A")))
