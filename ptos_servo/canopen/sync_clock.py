"""The SYNC every T, from python-canopen's SYNC producer (``network.sync``; pure).

On SocketCAN the producer's periodic send is python-can's broadcast-manager task: the
kernel sends each SYNC at its instant, no thread of this process involved; on ``slcan`` (a
serial adapter) python-can's periodic send is used as well. On python-can's in-process
``virtual`` bus, where the emulated drives answer, its thread-based periodic send would
catch up on a period it was late for with SYNCs sent back to back (after a 20 ms stall of
the process, ten SYNCs within a fraction of a millisecond: ten cycles that are none); there
:class:`SyncClock` sends ``network.sync.transmit()`` from a thread of its own at the
instants t0 + k T and leaves out the instants it missed (counted in :attr:`SyncClock.skipped`).
"""

from __future__ import annotations

import math
import threading
import time

import canopen

#: interfaces whose SYNC is python-can's periodic send (SocketCAN: the kernel's exact instants)
LIBRARY_PERIODIC = ("socketcan", "slcan")


class SyncClock:
    """SYNC every ``period`` [s] on ``network``."""

    def __init__(self, network: canopen.Network, period: float, interface: str) -> None:
        self.network = network
        self.period = period
        self.library = interface in LIBRARY_PERIODIC
        self.skipped = 0
        self.sent = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        if self.library:
            self.network.sync.start(self.period)
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="canopen-sync", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        due = time.perf_counter()
        while not self._stop.is_set():
            self.network.sync.transmit()
            self.sent += 1
            due += self.period
            late = time.perf_counter() - due
            if late > 0.0:  # missed instants are left out, not sent late in a burst
                missed = math.floor(late / self.period) + 1
                self.skipped += missed
                due += missed * self.period
            self._stop.wait(max(0.0, due - time.perf_counter()))

    def stop(self) -> None:
        if self.library:
            self.network.sync.stop()
            return
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
        self._thread = None
