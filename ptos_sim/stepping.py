"""How the simulator node steps its plant: settings, held command, lockstep pairing.

Pure logic (no rclpy) wired by :mod:`ptos_servo.nodes.simulator`:

* :class:`SimulatorSettings` -- node-level parameters (plant kind, real-time or lockstep,
  sample period, motor_state rate, timeouts).
* :class:`CommandHold` -- real-time mode: the latest i_q* [A] is held between arrivals and
  drops to 0 A when none arrived for longer than ``command_timeout`` (a drive's watchdog).
* :class:`LockstepGate` -- lockstep mode: the plant advances one period only when the
  command answering the last published encoder sample (same stamp) has arrived; when none
  arrives within ``lockstep_timeout`` of wall time the gate expires (fault, not a hang).
* :class:`LockstepSchedule` -- lockstep mode: where the run ends (``stop_time``) and at
  which samples a set-point is due (``setpoint_period``), so that a scheduled set-point
  takes effect at exactly its simulated instant, run after run.
* :func:`make_plant` -- the configured :class:`~ptos_sim.plant.Plant` with a load torque
  that can change at run time (:class:`RuntimeLoad`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ptos_servo.errors import ParameterError
from ptos_sim.params import PmsmConfig, check_range
from ptos_sim.plant import Plant

PLANTS: tuple[str, ...] = ("pmsm", "double_integrator")
MODES: tuple[str, ...] = ("realtime", "lockstep")

#: Simulator fault bits (reported in logs).
FAULT_COMMAND_TIMEOUT = 1
FAULT_LOCKSTEP_TIMEOUT = 2
FAULT_NAMES = {
    FAULT_COMMAND_TIMEOUT: "no i_q command within command_timeout: i_q* = 0",
    FAULT_LOCKSTEP_TIMEOUT: "lockstep: no command answered the last encoder sample; stepping with 0 A",
}


@dataclass(frozen=True)
class SimulatorSettings:
    """Simulator-node parameters (SI units).

    Attributes:
        plant: ``"pmsm"`` (model (22) with current loops) or ``"double_integrator"`` (1).
        mode: ``"realtime"`` (wall clock, latest command held) or ``"lockstep"``.
        period: encoder sample period = controller period T [s].
        motor_state_rate: MotorState publication rate [Hz] (at most 1/period).
        command_timeout: real-time mode: i_q* = 0 after this long without a command [s].
        lockstep_timeout: lockstep mode: wall time to wait for the answering command [s].
        lockstep_start_delay: lockstep mode: wall time between discovering the controller
            and the first sample, so late-joining nodes are ready [s].
        lockstep_subscribers: lockstep mode: encoder subscribers (the controller, a
            recorder, ...) to discover before the first sample.
        stop_time: lockstep mode: simulated time at which the run ends [s]: /clock shows it
            once more and no further sample is published (inf: never).
        setpoint_period: lockstep mode: a set-point is due at every multiple of this
            simulated time from t = 0 [s] (0: none); the encoder sample of that instant is
            published only once the simulator has seen that set-point arrive (or after
            ``lockstep_timeout``), so the controller steps with it at exactly that sample.
    """

    plant: str = "pmsm"
    mode: str = "realtime"
    period: float = 0.002
    motor_state_rate: float = 100.0
    command_timeout: float = 0.02
    lockstep_timeout: float = 0.5
    lockstep_start_delay: float = 0.5
    lockstep_subscribers: int = 1
    stop_time: float = math.inf
    setpoint_period: float = 0.0

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise ParameterError(f"plant = {self.plant!r} is outside the allowed values {PLANTS}")
        if self.mode not in MODES:
            raise ParameterError(f"mode = {self.mode!r} is outside the allowed values {MODES}")
        check_range("period", self.period, 1e-5, 1.0)
        check_range("motor_state_rate", self.motor_state_rate, 0.0, 1.0 / self.period, low_open=True)
        check_range("command_timeout", self.command_timeout, 0.0, 10.0, low_open=True)
        check_range("lockstep_timeout", self.lockstep_timeout, 0.0, 60.0, low_open=True)
        check_range("lockstep_start_delay", self.lockstep_start_delay, 0.0, 60.0)
        check_range("lockstep_subscribers", self.lockstep_subscribers, 1, 100, integer=True)
        if not (self.stop_time == math.inf or self.stop_time >= 0.0):  # NaN fails both
            raise ParameterError(f"stop_time = {self.stop_time!r}: allowed range is [0, inf]")
        check_range("setpoint_period", self.setpoint_period, 0.0, 1e6)

    @property
    def motor_state_every(self) -> int:
        """Publish MotorState every this many samples."""
        return max(1, round(1.0 / (self.motor_state_rate * self.period)))


class CommandHold:
    """The i_q* [A] a drive applies: the latest finite command, 0 A once it is stale."""

    def __init__(self, timeout: float) -> None:
        self.timeout = float(timeout)
        self._iq = 0.0
        self._at: float | None = None

    def receive(self, iq: float, now: float) -> bool:
        """Take a command received at ``now`` [s]; a non-finite one is refused (False)."""
        if not math.isfinite(iq):
            return False
        self._iq, self._at = float(iq), now
        return True

    def stale(self, now: float) -> bool:
        """True when no command arrived within the timeout (or none ever)."""
        return self._at is None or now - self._at > self.timeout

    def current(self, now: float) -> float:
        """i_q* to apply at ``now``: the held command, or 0 A when stale."""
        return 0.0 if self.stale(now) else self._iq


class LockstepGate:
    """Pairs each published encoder sample with the command that answers it (by stamp)."""

    def __init__(self, timeout: float) -> None:
        self.timeout = float(timeout)
        self._awaiting: int | None = None
        self._since = 0.0

    @property
    def awaiting(self) -> int | None:
        """Stamp [ns] of the sample waiting for its answer, or None."""
        return self._awaiting

    def sent(self, stamp_ns: int, wall_now: float) -> None:
        """A sample stamped ``stamp_ns`` was published at wall time ``wall_now`` [s]."""
        self._awaiting, self._since = int(stamp_ns), wall_now

    def answers(self, stamp_ns: int) -> bool:
        """True (once) when a command stamped ``stamp_ns`` answers the awaited sample."""
        if self._awaiting is not None and int(stamp_ns) == self._awaiting:
            self._awaiting = None
            return True
        return False

    def expired(self, wall_now: float) -> bool:
        """True (once) when the awaited answer is later than the timeout."""
        if self._awaiting is not None and wall_now - self._since > self.timeout:
            self._awaiting = None
            return True
        return False


class LockstepSchedule:
    """Which lockstep samples end the run or wait for a set-point (sample k at t = k T)."""

    def __init__(self, settings: SimulatorSettings) -> None:
        self._period_ns = round(settings.period * 1e9)
        self._setpoint_ns = round(settings.setpoint_period * 1e9)
        self._stop_ns = math.inf if settings.stop_time == math.inf else round(settings.stop_time * 1e9)

    def ends(self, k: int) -> bool:
        """Sample k is at or past ``stop_time``: publish its /clock, nothing more."""
        return k * self._period_ns >= self._stop_ns

    def setpoints_due(self, k: int) -> int:
        """How many set-points must have arrived before sample k is published (0: none):
        those due at i * setpoint_period <= k * period, i = 0, 1, ... (a driver on /clock
        publishes set-point i as soon as the clock shows its instant)."""
        return k * self._period_ns // self._setpoint_ns + 1 if self._setpoint_ns else 0


class RuntimeLoad:
    """The load torque T_L(t, omega_r) [N m] the node changes at run time (parameter
    ``load_torque`` and topic ``load_torque``); a load function of :mod:`ptos_sim.pmsm`."""

    def __init__(self, torque: float = 0.0) -> None:
        self.set(torque)

    def set(self, torque: float) -> None:
        """Change T_L [N m]; the plant uses it from its next current-loop tick / advance."""
        check_range("load_torque", torque, -1e3, 1e3)
        self.torque = float(torque)

    def __call__(self, t: float, omega_r: float) -> float:
        return self.torque


def make_plant(settings: SimulatorSettings, config: PmsmConfig, *,
               exact_position: bool = False) -> tuple[Plant, RuntimeLoad]:
    """The plant named by ``settings.plant`` built from ``config`` and its run-time load.

    The double integrator (1) sees the load as the input disturbance d = -T_L / k_t [A];
    its encoder counts ``config.encoder.counts_per_rev``, or with ``exact_position`` it
    reports the exact position (the paper's simulation study, ``ptos offline``).
    """
    load = RuntimeLoad(config.load_torque)
    if settings.plant == "pmsm":
        from ptos_sim.pmsm import PmsmPlant

        return PmsmPlant(config, load=load), load
    from ptos_sim.double_integrator import DoubleIntegrator

    k_t = config.motor.k_t
    plant = DoubleIntegrator(b=config.motor.b, disturbance=lambda _t: -load.torque / k_t,
                             counts_per_rev=None if exact_position else config.encoder.counts_per_rev)
    return plant, load
