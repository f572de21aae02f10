"""The bus cycle's bookkeeping: SYNCs, the TPDOs answering them, the commands (pure).

Cycle k opens at SYNC k (its stamp: the SYNC's instant [ns]). Each drive answers every
SYNC with its TPDO(s), in order, so a drive's n-th sample answers the n-th SYNC since it
was first heard: its sample goes to the cycle after the one its previous sample went to --
kept within the open cycles, the newest and the one before, because a drive (or the
master's reader) held up by a busy machine answers SYNC k after SYNC k+1 was sent, and that
answer still is the sample of t_k. A cycle is handed on (:meth:`CycleBook.sample` returns
it, to be published as one JointState) once every drive's sample is in; it closes at the
SYNC after next (k + 2), handed on with the samples that came if it was not yet, the drives
without one counted missing (:attr:`CycleBook.missing_run`: in a row, up to now).

Commands are paired with samples by stamp, the simulator node's rule: a command's
``header.stamp`` is the stamp of the sample it answers. It is **on time** when it answers
the newest cycle (it goes out as RPDO before the next SYNC and acts at it), **late** when
it answers an earlier one (it acts at a later SYNC than the controller planned),
**unknown** when it answers no sample published here. Every valid command is applied.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Sequence

#: Stamps of published cycles remembered for pairing late commands (a second at 500 Hz).
KEPT = 500
#: Cycles open at once: the newest and the one before (late answers to it still count).
OPEN = 2


@dataclass
class JointSample:
    """One drive's TPDO values, converted (SI)."""

    position: float
    statusword: int
    effort: float | None = None
    velocity: float | None = None
    mode: int | None = None


@dataclass
class Cycle:
    """One SYNC and the samples of its TPDOs (joint -> sample)."""

    index: int
    stamp_ns: int
    samples: dict[str, JointSample] = field(default_factory=dict)
    published: bool = False
    parts: dict[str, int] = field(default_factory=dict)  # TPDO frames in, per joint


class CycleBook:
    """SYNC -> cycles, TPDOs -> samples, commands -> on time / late / unknown.

    Args:
        joints: the joints of the drives (each drive one JointSample a cycle).
        frames: TPDOs per drive and cycle (1, or 2 with velocity mapped).
    """

    def __init__(self, joints: Sequence[str], frames: int = 1) -> None:
        self.joints = list(joints)
        self.frames = frames
        self.open: list[Cycle] = []
        self.cycles = 0
        self._published: OrderedDict[int, int] = OrderedDict()  # stamp -> cycle index
        # joint -> index of the cycle its next sample is for (a drive's first: the newest)
        self._next: dict[str, int] = {}
        self.restart()

    def restart(self) -> None:
        """Count afresh (from when every drive is operational): missing samples, commands."""
        self.missing = {j: 0 for j in self.joints}       # closed cycles without the joint
        self.missing_run = {j: 0 for j in self.joints}   # ... in a row, up to now
        self.on_time = self.late = self.unknown = self.published = 0
        self._published.clear()

    @property
    def newest(self) -> Cycle | None:
        return self.open[-1] if self.open else None

    def sync(self, stamp_ns: int) -> Cycle | None:
        """SYNC at ``stamp_ns`` opens a cycle; the one it closes is returned when it had
        samples that were not handed on yet (to publish with what came), else None."""
        self.cycles += 1
        self.open.append(Cycle(self.cycles, int(stamp_ns)))
        if len(self.open) <= OPEN:
            return None
        closed = self.open.pop(0)
        for joint in self.joints:
            if closed.parts.get(joint, 0) >= self.frames:
                self.missing_run[joint] = 0
            else:
                self.missing[joint] += 1
                self.missing_run[joint] += 1
        if not closed.published and closed.samples:
            return self._publish(closed)
        return None

    def sample(self, joint: str, values: JointSample, merge: bool = False) -> Cycle | None:
        """A TPDO of ``joint`` (``merge``: a further frame of the drive's sample adds its
        values); the cycle it completes, else None."""
        if not self.open:
            return None
        first, last = self.open[0].index, self.open[-1].index
        target = min(max(self._next.get(joint, last), first), last)
        cycle = self.open[target - first]
        if merge and joint in cycle.samples:
            old = cycle.samples[joint]
            old.velocity = values.velocity if values.velocity is not None else old.velocity
            old.mode = values.mode if values.mode is not None else old.mode
        elif joint not in cycle.samples:
            cycle.samples[joint] = values
        cycle.parts[joint] = cycle.parts.get(joint, 0) + 1
        if cycle.parts[joint] >= self.frames:
            self._next[joint] = target + 1
        if not cycle.published and all(cycle.parts.get(j, 0) >= self.frames for j in self.joints):
            return self._publish(cycle)
        return None

    def _publish(self, cycle: Cycle) -> Cycle:
        cycle.published = True
        self.published += 1
        self._published[cycle.stamp_ns] = cycle.index
        if len(self._published) > KEPT:
            self._published.popitem(last=False)
        return cycle

    def command(self, stamp_ns: int) -> str:
        """A command answering the sample stamped ``stamp_ns``: ``on_time``, ``late`` or
        ``unknown`` (counted)."""
        newest = self.newest
        if newest is not None and int(stamp_ns) == newest.stamp_ns:
            self.on_time += 1
            return "on_time"
        if int(stamp_ns) in self._published:
            self.late += 1
            return "late"
        self.unknown += 1
        return "unknown"

    @property
    def answered_fraction(self) -> float:
        """Commands on time / cycles handed on (NaN before the first)."""
        return self.on_time / self.published if self.published else float("nan")
