"""Lockstep stepping of the simulated axis: simulated time advances with the loop (pure).

Sample k is at t_k = k T (T = ``period``; /clock shows it). The plant advances from t_k
to t_k+1 only once the command stamped t_k has arrived
(:class:`~ptos_sim.stepping.LockstepGate`), with that command held over the period, so
the loop is deterministic and runs as fast as the controller answers:

    x(t_k+1) = Φ(x(t_k), i_q*_k, T).

The command goes through the drive's stage (:class:`~ptos_sim.command.CurrentLimit`) and
its watchdog (:class:`~ptos_sim.stepping.CommandHold` on simulated time): a refused
(non-finite) answer still answers sample k, and the last valid reference is applied, 0 A
once it is older than ``command_timeout``. No answer within ``lockstep_timeout`` of wall
time: fault ``FAULT_LOCKSTEP_TIMEOUT`` and a step with 0 A (the run does not hang).

Start: once discovery is complete -- the node's encoder publisher matched to
``lockstep_subscribers`` subscriptions, its iq_command subscription to a publisher, and
``lockstep_recorders`` recorders on the controller's topics -- sample 0 is published (the
node decides what "ready" means; :meth:`LockstepStrategy.watch`). With ``setpoint_period``
the sample of each instant a set-point is due is held
back until the simulator has seen that set-point (or ``lockstep_timeout`` passed), so the
controller steps with it at exactly that sample; at ``stop_time`` /clock is published once
more and the run ends (:class:`~ptos_sim.stepping.LockstepSchedule`).
"""

from __future__ import annotations

from typing import Callable

from ptos_sim.plant import Plant
from ptos_sim.sampling import StepOutput, Strategy
from ptos_sim.stepping import (FAULT_LOCKSTEP_TIMEOUT, CommandHold, LockstepGate,
                               LockstepSchedule, SimulatorSettings)

#: A sample held for its set-point waits at most this many ``lockstep_timeout`` of wall time
#: (the driver's discovery of its subscribers on a loaded machine takes longer than a
#: command's answer; a set-point that never comes still does not hang the run)
SETPOINT_TIMEOUT_FACTOR = 10


class LockstepStrategy(Strategy):
    """Lockstep mode: one period per answered sample; /clock from the samples' stamps.

    Args:
        plant: the plant (reset).
        settings: the simulator settings.

    Attributes:
        running: sample 0 was published.
        ended: ``stop_time`` was reached.
    """

    def __init__(self, plant: Plant, settings: SimulatorSettings) -> None:
        super().__init__(plant, settings)
        self._period = settings.period
        self._period_ns = round(settings.period * 1e9)
        self._gate = LockstepGate(settings.lockstep_timeout)
        self._hold = CommandHold(settings.command_timeout)
        self._schedule = LockstepSchedule(settings)
        self._held_since: float | None = None  # a sample waiting for its set-point
        self._setpoints_seen = 0
        self.running = False
        self.ended = False

    def update(self, settings: SimulatorSettings) -> None:
        self._gate.timeout = settings.lockstep_timeout
        self._hold.timeout = settings.command_timeout

    @property
    def time_ns(self) -> int:
        """Simulated time of the next sample to publish [ns]."""
        return self.samples * self._period_ns

    # --- events -------------------------------------------------------------------------
    def command(self, iq: float, stamp_ns: int, wall: float) -> StepOutput:
        """A command stamped ``stamp_ns`` arrived at wall time ``wall`` [s]: step when it
        answers the awaited sample (anything else is a late or repeated answer: ignored)."""
        if not self._gate.answers(stamp_ns):
            return StepOutput()
        out = StepOutput(faults=self.latched)
        t = stamp_ns * 1e-9
        taken = self._take(iq, wall, out)
        if taken is not None:
            self._hold.receive(taken, t)
        self._step(self._hold.current(t), wall, out)
        return out

    def setpoint(self, wall: float) -> StepOutput:
        """A set-point was seen at wall time ``wall`` [s]: release the sample waiting for it
        (the controller's own copy may still be on its way: its sample waits for it on the
        controller's side, ``setpoint_period`` of SupervisionParams)."""
        self._setpoints_seen += 1
        out = StepOutput()
        if self._held_since is not None and self._setpoints_seen >= self._due():
            self._release(wall, out)
        return out

    def watch(self, wall: float, ready: Callable[[], bool]) -> StepOutput:
        """The watch timer at wall time ``wall`` [s]: start once ``ready()`` (discovery has
        matched the subscribers and a commander); time out an unanswered sample or a
        set-point that did not come."""
        out = StepOutput()
        if (self._held_since is not None
                and wall - self._held_since > SETPOINT_TIMEOUT_FACTOR * self._gate.timeout):
            out.note("warning", f"lockstep: the set-point due at t = {self.time_ns * 1e-9:.6f} s "
                                f"did not arrive within {SETPOINT_TIMEOUT_FACTOR} x lockstep_timeout; "
                                "going on without it")
            self._setpoints_seen = self._due()
            self._release(wall, out)
        elif self.ended:
            pass
        elif self.running:
            if self._gate.expired(wall):
                out.faults = FAULT_LOCKSTEP_TIMEOUT | self.latched
                self._step(0.0, wall, out)
        elif ready():
            self.running = True
            out.note("info", "lockstep: controller found, starting at t = 0")
            self._next_sample(wall, out)
        return out

    # --- the steps ----------------------------------------------------------------------
    def _due(self) -> int:
        return self._schedule.setpoints_due(self.samples)

    def _step(self, iq_ref: float, wall: float, out: StepOutput) -> None:
        """Advance one period with ``iq_ref`` [A], then the next sample."""
        self.iq_ref = iq_ref
        self.plant.advance(iq_ref, self._period)
        self._next_sample(wall, out)

    def _next_sample(self, wall: float, out: StepOutput) -> None:
        """/clock at the next sample's time; the sample itself unless the run ends there or
        it waits for a set-point."""
        out.clock_ns = ns = self.time_ns
        if self._schedule.ends(self.samples):
            self.ended = True
            out.note("info", f"lockstep: stop_time reached at t = {ns * 1e-9:.6f} s")
        elif self._setpoints_seen < self._due():
            self._held_since = wall  # released by setpoint() or watch()
        else:
            self._release(wall, out)

    def _release(self, wall: float, out: StepOutput) -> None:
        self._held_since = None
        ns = self.time_ns
        out.sample = self._sample(ns)
        self._gate.sent(ns, wall)
