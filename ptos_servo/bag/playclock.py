"""The replay's playback clock: time since the start of a pass that stands still while paused
(pure, no rclpy).

Playback time p [s] (the schedule's ``event.at``, :func:`ptos_servo.bag.playback.playback_schedule`)
advances with the monotonic clock m [s] except while paused:

    p(m) = m - m_0 - (the paused time since m_0)

so a pause of length P delays every later message by exactly P and keeps the recorded
spacing on both sides of it, as ``ros2 bag play``'s pause does. :meth:`PlayClock.wait_until`
blocks until p reaches a schedule time (and the clock is not paused); the pause and resume
calls come from another thread (the replayer's services) and wake it.
"""

from __future__ import annotations

import threading
import time
from typing import Callable

#: Longest single wait [s]: a set stop event is seen at least this often.
STOP_POLL = 0.05


class PlayClock:
    """Playback time [s] that stops while paused; thread-safe.

    Args:
        paused: start paused (``ptos replay --start-paused``).
        now: the monotonic time source [s] (injected by tests).
    """

    def __init__(self, paused: bool = False, now: Callable[[], float] = time.monotonic) -> None:
        self._now = now
        self._changed = threading.Condition()
        self._origin = now()
        self._paused_at: float | None = self._origin if paused else None

    @property
    def paused(self) -> bool:
        with self._changed:
            return self._paused_at is not None

    def restart(self) -> None:
        """Playback time 0 now (a new pass); the paused state is kept."""
        with self._changed:
            now = self._now()
            self._origin = now
            if self._paused_at is not None:
                self._paused_at = now

    def elapsed(self) -> float:
        """The playback time p [s] (frozen while paused)."""
        with self._changed:
            return (self._paused_at if self._paused_at is not None else self._now()) - self._origin

    def pause(self) -> bool:
        """Stop the playback time; False if it was paused already."""
        with self._changed:
            if self._paused_at is not None:
                return False
            self._paused_at = self._now()
            self._changed.notify_all()
            return True

    def resume(self) -> bool:
        """Let the playback time run on from where it stopped; False if it was not paused."""
        with self._changed:
            if self._paused_at is None:
                return False
            self._origin += self._now() - self._paused_at
            self._paused_at = None
            self._changed.notify_all()
            return True

    def toggle(self) -> bool:
        """Pause when playing, resume when paused; True if paused now."""
        with self._changed:
            if self._paused_at is None:
                self.pause()
                return True
            self.resume()
            return False

    def wait_until(self, at: float, stop: threading.Event) -> bool:
        """Block until the playback time reaches ``at`` [s] while not paused; False when
        ``stop`` is set first."""
        with self._changed:
            while not stop.is_set():
                if self._paused_at is None:
                    left = at - (self._now() - self._origin)
                    if left <= 0.0:
                        return True
                else:
                    left = STOP_POLL
                self._changed.wait(min(left, STOP_POLL))
            return False
