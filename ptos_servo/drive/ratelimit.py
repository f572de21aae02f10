"""Log lines at most a few per interval and key, on the loop's own time (pure).

A flood of set-points (10,000 a second) must not flood the log: writing a line costs far
more than a control sample. Suppressed repeats are counted and the count is reported with
the next line of the same key.
"""

from __future__ import annotations

from collections import deque
from typing import Protocol


class Logger(Protocol):
    """What the loop logs to (an rclpy logger has these)."""

    def info(self, message: str) -> object: ...

    def warning(self, message: str) -> object: ...

    def error(self, message: str) -> object: ...


class NullLogger:
    """Discards every line."""

    def info(self, message: str) -> None:
        pass

    def warning(self, message: str) -> None:
        pass

    def error(self, message: str) -> None:
        pass


def write(logger: Logger, level: str, text: str) -> None:
    """``text`` to ``logger`` at ``level`` (info, warning, anything else: error)."""
    # one call site per severity: rclpy's logger refuses a call site whose severity changes
    if level == "info":
        logger.info(text)
    elif level == "warning":
        logger.warning(text)
    else:
        logger.error(text)


class RateLimitedLog:
    """``say(key, level, text, now)`` logs at most ``burst`` lines per ``interval`` [s] of
    each key: a few set-points in a row are all logged, a flood gives ``burst`` lines a
    second.

    Args:
        logger: where lines go.
        interval: the window [s]; 0 logs every line.
        burst: lines of one key allowed within one window.
    """

    def __init__(self, logger: Logger, interval: float, burst: int = 5) -> None:
        self.logger = logger
        self.interval = float(interval)
        self.burst = int(burst)
        self._times: dict[str, deque[float]] = {}
        self._suppressed: dict[str, int] = {}

    def say(self, key: str, level: str, text: str, now: float) -> bool:
        """Log ``text`` at ``level`` (info/warning/error) unless ``key`` already had ``burst``
        lines in the last ``interval``; returns True when it was logged."""
        times = self._times.get(key)
        if times is None:
            times = self._times[key] = deque(maxlen=self.burst)
        if len(times) == times.maxlen and now - times[0] < self.interval:
            self._suppressed[key] = self._suppressed.get(key, 0) + 1
            return False
        times.append(now)
        skipped = self._suppressed.pop(key, 0)
        if skipped:
            text = f"{text} ({skipped} similar lines suppressed)"
        write(self.logger, level, text)
        return True


class DeferredLogger:
    """A logger that holds its lines while the drive answers a sample: the command goes out
    first, the lines after it (:meth:`hold` ... :meth:`release`). An rclpy line with /rosout
    costs ~0.7 ms on a 2-core machine, a third of a sample period: written in the cycle, a
    set-point's line would delay the command answering the move's first sample by that much
    (doc/design-notes.md). Outside a hold,
    lines are written at once.
    """

    def __init__(self, logger: Logger) -> None:
        self.logger = logger
        self._held: list[tuple[str, str]] | None = None

    def hold(self) -> None:
        """Hold the lines from now on until :meth:`release`."""
        if self._held is None:
            self._held = []

    def release(self) -> None:
        """Write the held lines, in order, and stop holding."""
        lines, self._held = self._held, None
        for level, text in lines or ():
            write(self.logger, level, text)

    def info(self, message: str) -> None:
        self._say("info", message)

    def warning(self, message: str) -> None:
        self._say("warning", message)

    def error(self, message: str) -> None:
        self._say("error", message)

    def _say(self, level: str, text: str) -> None:
        if self._held is None:
            write(self.logger, level, text)
        else:
            self._held.append((level, text))

