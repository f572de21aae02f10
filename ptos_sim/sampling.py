"""What a simulator strategy hands its node, and the part both strategies share (pure).

A strategy (:class:`~ptos_sim.realtime.RealtimeStrategy`,
:class:`~ptos_sim.lockstep.LockstepStrategy`) owns the plant and every per-event decision;
each event method returns a :class:`StepOutput` that the node carries out in this order:
report ``faults`` (logged on their edges), log ``notes``, publish ``/clock`` at
``clock_ns``, publish ``sample`` (encoder, and
MotorState when it carries one). Times: ``*_ns`` are stamps [ns] on the node's clock
(real time) or simulated time (lockstep); other times are seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from ptos_sim.command import CurrentLimit
from ptos_sim.plant import Plant
from ptos_sim.stepping import FAULT_MULTIPLE_MASTERS, SimulatorSettings

@dataclass(frozen=True)
class Note:
    """A log line: ``level`` is ``"info"`` or ``"warning"``."""

    level: str
    text: str


@dataclass(frozen=True)
class Sample:
    """One encoder sample to publish.

    Attributes:
        stamp_ns: header stamp [ns].
        position: the encoder reading [rad].
        motor_state: the MotorState fields (SI units) when one is due with this sample,
            else None: the plant's :meth:`~ptos_sim.plant.Plant.state` plus ``iq_ref``
            (the reference the drive applies from this instant, after ``current_limit``,
            [A]) and the counts ``commands_clamped``, ``commands_rejected``.
    """

    stamp_ns: int
    position: float
    motor_state: Mapping[str, Any] | None = None


@dataclass
class StepOutput:
    """What the node must do after one event (see the module docstring for the order).

    Attributes:
        faults: simulator fault bits now (``FAULT_*`` of :mod:`ptos_sim.stepping`), or None
            (this event says nothing about faults).
        notes: log lines.
        clock_ns: lockstep: publish /clock showing this time [ns], or None.
        sample: the encoder sample to publish, or None.
    """

    faults: int | None = None
    notes: list[Note] = field(default_factory=list)
    clock_ns: int | None = None
    sample: Sample | None = None

    def note(self, level: str, text: str | None) -> None:
        """Add a log line (nothing when ``text`` is None)."""
        if text is not None:
            self.notes.append(Note(level, text))


class Strategy:
    """The plant, its drive's reference stage and the sample count both strategies share.

    Args:
        plant: the plant to step (reset by the caller).
        settings: the simulator settings (``motor_state_every``, ``current_limit``).

    Attributes:
        plant: the plant.
        samples: encoder samples published so far.
        iq_ref: the reference [A] the drive applies now (after the current limit).
    """

    def __init__(self, plant: Plant, settings: SimulatorSettings) -> None:
        self.plant = plant
        self.samples = 0
        self.iq_ref = 0.0
        self.limit = CurrentLimit(settings.current_limit)
        self._every = settings.motor_state_every
        self.latched = 0  # FAULT_MULTIPLE_MASTERS once a second commander appeared

    def command_sources(self, count: int) -> StepOutput:
        """The publishers on iq_command are now ``count``: more than one (two controllers on
        one axis) latches FAULT_MULTIPLE_MASTERS, and from then on every command is taken
        as 0 A (the axis is never driven by two masters); a count back to one keeps it."""
        if count > 1 and not self.latched:
            self.latched = FAULT_MULTIPLE_MASTERS
            self.iq_ref = 0.0
            return StepOutput(faults=self.latched, notes=[Note(
                "warning", f"{count} publishers on iq_command: commanding 0 A until restarted")])
        return StepOutput()

    def update(self, settings: SimulatorSettings) -> None:
        """Take the run-time changeable settings (timeouts); subclasses extend."""

    def _take(self, iq: float, now: float, out: StepOutput) -> float | None:
        """The reference [A] the drive takes from a command received at ``now`` [s]
        (clamped), or None for a refused one; its warning, if any, goes to ``out``."""
        intake = self.limit.take(iq, now)
        out.note("warning", intake.note)
        if self.latched:
            return 0.0  # two masters: neither drives the axis
        return intake.iq

    def _sample(self, stamp_ns: int) -> Sample:
        """The plant's encoder sample now, with MotorState every ``motor_state_every``."""
        state: dict[str, Any] | None = None
        if self.samples % self._every == 0:
            state = dict(self.plant.state())
            state.update(iq_ref=self.iq_ref, commands_clamped=self.limit.clamped,
                         commands_rejected=self.limit.rejected, fault_bits=self.latched)
        self.samples += 1
        return Sample(stamp_ns, self.plant.encoder_position(), state)
