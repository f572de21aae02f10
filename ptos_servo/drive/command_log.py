"""What the drive got and when: the commands sent, for the measured sample timing (pure).

With ``sample_timing = "measured"`` (:mod:`ptos_servo.core.observer`) the observer is told,
for each interval between two samples, the command as it acted over it. The controller
records each command it sends with its latency after the sample it answers (its own
measurement at the publication, on the clock the samples are stamped with); the command
acts from that sample's stamp + the latency + ``input_delay`` (the delivery beyond the
publication) until the next one acts. A latency outside (0, LATENCY_LIMIT] (NaN,
negative, a stamp of another clock or of a replayed bag) counts as 0: the command acts at
its sample. Times [s], currents [A].
"""

from __future__ import annotations

import statistics
from collections import deque

from ptos_servo.core.observer import SampleTiming

#: commands kept (a stall of this many samples is answered in a burst of as many commands,
#: all of them needed for the intervals still to come)
COMMAND_LOG = 512
#: commands whose median delay is the lead the law predicts the state by
LEAD_WINDOW = 15
#: largest latency taken as measured [s]: beyond, the sample's stamp is not on this clock
LATENCY_LIMIT = 1.0


class CommandLog:
    """The commands sent, (the instant each acts, u), in the order sent (so in time order:
    one controller publishes them one after the other).

    Args:
        input_delay: the delivery beyond the publication [s].
    """

    def __init__(self, input_delay: float = 0.0) -> None:
        self.input_delay = float(input_delay)
        self._sent: deque[tuple[float, float]] = deque(maxlen=COMMAND_LOG)
        self._delays: deque[float] = deque(maxlen=LEAD_WINDOW)

    def sent(self, stamp: float, latency: float, u: float) -> None:
        """A command u [A] answering the sample stamped ``stamp`` [s] was published
        ``latency`` [s] after it."""
        plausible = 0.0 < latency <= LATENCY_LIMIT  # False for NaN
        delay = (latency if plausible else 0.0) + self.input_delay
        self._sent.append((stamp + delay, float(u)))
        self._delays.append(delay)

    def timing(self, start: float, dt: float, lead_limit: float) -> SampleTiming:
        """The interval [start, start + dt) [s]: the commands as they acted over it (0 A
        before the first), and the lead for the command answering its end, the median delay
        of the last LEAD_WINDOW commands (input_delay before any), at most ``lead_limit``."""
        sent = self._sent
        end = start + dt
        while len(sent) > 1 and sent[1][0] <= start:  # superseded before the interval
            sent.popleft()
        acting = 0.0
        later: list[tuple[float, float]] = []
        for t, u in sent:
            if t <= start:
                acting = u
            elif t < end:
                later.append((t - start, u))
            else:
                break
        lead = statistics.median(self._delays) if self._delays else self.input_delay
        return SampleTiming(dt, ((0.0, acting), *later), min(lead, lead_limit))
