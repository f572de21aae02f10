"""The master's latched faults: per drive and of the bus (pure).

A fault latches with its first reason (later ones of the same drive are added to it); it
stays until :meth:`FaultLatch.clear` (the master's recover). Reasons are one line naming
the drive and the code (``drive 2 (j2): EMCY 0x2310 (continuous over-current), ...``).
"""

from __future__ import annotations

import threading


class FaultLatch:
    """Latched reasons by node id, and the bus's own."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._drives: dict[int, list[str]] = {}
        self.bus = ""
        self.latched = 0  # faults latched since start

    def latch(self, node_id: int, reason: str) -> bool:
        """Latch ``reason`` for ``node_id``; True when it is new (not already latched)."""
        with self._lock:
            reasons = self._drives.setdefault(node_id, [])
            if reason in reasons:
                return False
            reasons.append(reason)
            self.latched += 1
            return True

    def latch_bus(self, reason: str) -> bool:
        """Latch a bus fault (every drive); True when none was latched before."""
        with self._lock:
            if self.bus:
                return False
            self.bus = reason
            self.latched += 1
            return True

    def of(self, node_id: int) -> str:
        """The reasons of ``node_id`` ("; "-joined), "" when none."""
        with self._lock:
            return "; ".join(self._drives.get(node_id, ()))

    def clear(self, node_id: int) -> None:
        with self._lock:
            self._drives.pop(node_id, None)

    def clear_bus(self) -> None:
        with self._lock:
            self.bus = ""

    def describe(self) -> str:
        """Every latched reason, bus first ("" when none)."""
        with self._lock:
            parts = ([self.bus] if self.bus else []) + [r for rs in self._drives.values() for r in rs]
        return "; ".join(parts)
