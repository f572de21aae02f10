"""Real-time stepping of the simulated axis: the plant follows the node's clock (pure).

A timer calls :meth:`RealtimeStrategy.tick` every period; each command calls
:meth:`RealtimeStrategy.command` when it arrives. The plant is integrated up to each
event's time with the reference applied until then, so a command takes effect at its
arrival (a drive applies a reference when it receives it), not at the next sample:

    x(t_a) = Φ(x(t_prev), i_q*_old, t_a − t_prev),  then i_q* ← the new reference.

The reference goes through the drive's stage (:class:`~ptos_sim.command.CurrentLimit`:
non-finite refused, the rest clamped to ±current_limit) and is held by the watchdog
(:class:`~ptos_sim.stepping.CommandHold`): 0 A when no valid command arrived for
``command_timeout`` (fault bit ``FAULT_COMMAND_TIMEOUT``).

Until the first valid command the rotor is held, as by a drive's holding brake before
servo-on: the plant's time does not advance, so a load torque does not turn an axis
nobody controls yet, and no command timeout is reported.
"""

from __future__ import annotations

from ptos_sim.plant import Plant
from ptos_sim.sampling import StepOutput, Strategy
from ptos_sim.stepping import FAULT_COMMAND_TIMEOUT, CommandHold, SimulatorSettings


class RealtimeStrategy(Strategy):
    """Real-time mode: integrate to each event's time, publish on every tick.

    Args:
        plant: the plant (reset), at rest behind the holding brake.
        settings: the simulator settings.
        now_ns: the node's clock at start [ns].
    """

    def __init__(self, plant: Plant, settings: SimulatorSettings, now_ns: int) -> None:
        super().__init__(plant, settings)
        self._hold = CommandHold(settings.command_timeout)
        self._t_plant = now_ns * 1e-9
        self.released = False

    def update(self, settings: SimulatorSettings) -> None:
        self._hold.timeout = settings.command_timeout

    def _advance_to(self, now: float) -> None:
        """Integrate the plant to ``now`` [s] with the reference applied until then."""
        if not self.released:  # the holding brake: the rotor stays where it is
            self._t_plant = now
        elif now > self._t_plant:
            self.plant.advance(self.iq_ref, now - self._t_plant)
            self._t_plant = now

    def command(self, iq: float, now_ns: int) -> StepOutput:
        """A command i_q* = ``iq`` [A] arrived at ``now_ns``: apply it from now on."""
        now = now_ns * 1e-9
        out = StepOutput()
        self._advance_to(now)
        taken = self._take(iq, now, out)
        if taken is not None and self._hold.receive(taken, now):
            if not self.released:
                self.released = True
                out.note("info", "first i_q command: holding brake released")
            self.iq_ref = self._hold.current(now)
        return out

    def tick(self, now_ns: int) -> StepOutput:
        """The sample timer at ``now_ns``: the sample to publish, stamped ``now_ns``, and
        the command-timeout fault (never while the brake holds)."""
        now = now_ns * 1e-9
        self._advance_to(now)
        stale = self.released and self._hold.stale(now)
        self.iq_ref = 0.0 if self.latched else self._hold.current(now)
        return StepOutput(faults=(FAULT_COMMAND_TIMEOUT if stale else 0) | self.latched,
                          sample=self._sample(now_ns))
