"""A plant whose current reference acts a fixed time after it is given (pure, no rclpy).

:class:`DelayedCommand` wraps any :class:`~ptos_sim.plant.Plant`: the reference given to
:meth:`~DelayedCommand.advance` at plant time t acts from t + ``delay`` until the next one
acts; before the first, 0 A. So a synchronous fieldbus drive, which applies the set-point
received in one cycle at the next SYNC, is the wrapped plant with ``delay`` = T (the
controller's sample period); a command that misses its SYNC acts at the one after, 2 T.
The integration is the wrapped plant's own, split at the instants a command starts to act
(exact for the double integrator; the PMSM's current loops see the reference change at
that instant). Times [s], currents [A].
"""

from __future__ import annotations

import math
from collections import deque
from typing import Mapping

from ptos_servo.validation import check_range
from ptos_sim.plant import Plant

#: Durations shorter than this are not integrated [s] (a split at a rounding distance).
MIN_SEGMENT = 1e-12


class DelayedCommand:
    """``plant`` with its reference acting ``delay`` [s] after it is given (>= 0)."""

    def __init__(self, plant: Plant, delay: float) -> None:
        check_range("delay", delay, 0.0, math.inf)
        self.plant = plant
        self.delay = float(delay)
        self._pending: deque[tuple[float, float]] = deque()  # (time it acts [s], u [A])
        self._acting = 0.0

    @property
    def time(self) -> float:
        return self.plant.time

    @property
    def position(self) -> float:
        return self.plant.position

    @property
    def speed(self) -> float:
        return self.plant.speed

    @property
    def disturbance(self) -> float:
        return self.plant.disturbance

    @property
    def acting(self) -> float:
        """The reference acting now [A]."""
        return self._acting

    def reset(self, position: float = 0.0, speed: float = 0.0) -> None:
        """The wrapped plant's reset; no command in flight, 0 A acting."""
        self.plant.reset(position, speed)
        self._pending.clear()
        self._acting = 0.0

    def advance(self, iq_ref: float, duration: float) -> None:
        """Give ``iq_ref`` [A] now (it acts ``delay`` later) and integrate ``duration`` [s]."""
        t = self.plant.time
        end = t + duration
        self._pending.append((t + self.delay, float(iq_ref)))
        pending = self._pending
        while pending and pending[0][0] <= t + MIN_SEGMENT:
            self._acting = pending.popleft()[1]
        while t < end - MIN_SEGMENT:
            until = min(end, pending[0][0]) if pending else end
            if until - t > MIN_SEGMENT:
                self.plant.advance(self._acting, until - t)
            t = until
            while pending and pending[0][0] <= t + MIN_SEGMENT:
                self._acting = pending.popleft()[1]

    def encoder_position(self) -> float:
        return self.plant.encoder_position()

    def state(self) -> Mapping[str, float]:
        return self.plant.state()
