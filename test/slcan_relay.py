"""Test equipment: a CAN bus between processes made of pseudo-terminals and python-can's slcan.

python-can's ``slcan`` interface talks the serial-line CAN protocol (Lawicel): a frame is
one ASCII line, ``t<id:3><dlc><data hex>\\r`` (``T<id:8>...`` extended, ``r``/``R`` remote),
and the adapter's commands (``S8`` bit rate, ``O`` open, ``C`` close, ...) are lines too.
:class:`SlcanRelay` opens ``ports`` pseudo-terminals and joins them like a bus: every frame
line a process writes to its terminal is written to every other terminal (not back to its
sender: a CAN controller does not receive its own frames); the adapter commands are
answered by nobody and dropped (python-can sends them without waiting for an answer). A
process opens ``can.Bus(interface="slcan", channel=relay.ports[k], sleep_after_open=0)``.

The terminals are raw (no echo, no line discipline), and the relay keeps each one's slave
side open, so a process that closes its end (or is killed) leaves the others' bus as it
was. The relay runs in a thread of the test process; :meth:`close` ends it.
"""

from __future__ import annotations

import os
import selectors
import threading
import tty

#: The first characters of the slcan lines that are frames (standard, extended, remote, FD).
FRAME_STARTS = frozenset(b"tTrRdDbBx")
#: The slcan line terminator.
CR = 0x0D
#: Bytes kept waiting for a terminal nobody reads before its lines are lost.
PENDING_LIMIT = 1 << 16


class SlcanRelay:
    """``ports`` pseudo-terminals joined as one CAN bus (>= 2); ``pending_limit``: the bytes
    kept for a terminal whose buffer is full before its lines are lost."""

    def __init__(self, ports: int = 2, pending_limit: int = PENDING_LIMIT) -> None:
        self.pending_limit = pending_limit
        if ports < 2:
            raise ValueError(f"ports = {ports}: a bus needs at least 2")
        self._masters: list[int] = []
        self._slaves: list[int] = []
        self.ports: list[str] = []
        for _ in range(ports):
            master, slave = os.openpty()
            tty.setraw(slave)
            os.set_blocking(master, False)
            self._masters.append(master)
            self._slaves.append(slave)
            self.ports.append(os.ttyname(slave))
        self._buffers = [bytearray() for _ in range(ports)]  # lines being read, per terminal
        self._pending = [bytearray() for _ in range(ports)]  # bytes to write, per terminal
        self.frames = 0  # frame lines relayed
        self.dropped = 0  # adapter command lines dropped
        self.lost = 0  # frame lines a terminal did not take (full: nobody reads it)
        self._wake_r, self._wake_w = os.pipe()
        self._selector = selectors.DefaultSelector()
        for index, master in enumerate(self._masters):
            self._selector.register(master, selectors.EVENT_READ, index)
        self._selector.register(self._wake_r, selectors.EVENT_READ, -1)
        self._thread = threading.Thread(target=self._run, name="slcan-relay", daemon=True)
        self._stop = False
        self._thread.start()

    def _run(self) -> None:
        while not self._stop:
            waiting = any(self._pending)
            for index in range(len(self._masters)) if waiting else ():
                self._flush(index)
            for key, _ in self._selector.select(timeout=0.002 if waiting else 0.5):
                index = key.data
                if index < 0:
                    return
                try:
                    chunk = os.read(self._masters[index], 4096)
                except (BlockingIOError, InterruptedError):
                    continue
                except OSError:  # the other side closed (EIO): nothing to read now
                    continue
                self._take(index, chunk)

    def _take(self, index: int, chunk: bytes) -> None:
        buffer = self._buffers[index]
        buffer.extend(chunk)
        while True:
            end = buffer.find(CR)
            if end < 0:
                return
            line = bytes(buffer[:end + 1])
            del buffer[:end + 1]
            if len(line) > 1 and line[0] in FRAME_STARTS:
                self.frames += 1
                for other in range(len(self._masters)):
                    if other != index:
                        self._write(other, line)
            else:
                self.dropped += 1

    def _write(self, index: int, line: bytes) -> None:
        """One line to terminal ``index``: what its buffer does not take now waits (in order)
        for the next turn; beyond ``pending_limit`` (nobody reads it: its process ended) whole
        lines are not taken, as by a node off the bus (counted in ``lost``)."""
        pending = self._pending[index]
        if len(pending) + len(line) > self.pending_limit:
            self.lost += 1
            return
        pending.extend(line)
        self._flush(index)

    def _flush(self, index: int) -> None:
        pending = self._pending[index]
        if not pending:
            return
        try:
            written = os.write(self._masters[index], pending)
        except (BlockingIOError, OSError):
            return
        del pending[:written]

    def close(self) -> None:
        """Stop the relay and close the terminals."""
        self._stop = True
        os.write(self._wake_w, b"x")
        self._thread.join(timeout=2.0)
        self._selector.close()
        for fd in (*self._masters, *self._slaves, self._wake_r, self._wake_w):
            os.close(fd)

    def __enter__(self) -> "SlcanRelay":
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
