"""How the simulator node steps its plant: settings, held command, lockstep pairing.

Pure logic (no rclpy) wired by :mod:`ptos_servo.nodes.simulator`:

* :class:`SimulatorSettings` -- node-level parameters (plant kind, real-time or lockstep,
  sample period, motor_state rate, timeouts, the drive's current limit).
* :class:`CommandHold` -- the latest valid i_q* [A] is held between arrivals and drops to
  0 A when none arrived for longer than ``command_timeout`` (a drive's watchdog; real time
  on the node's clock, lockstep on simulated time).
* :class:`LockstepGate` -- lockstep mode: the plant advances one period only when the
  command answering the last published encoder sample (same stamp) has arrived; when none
  arrives within ``lockstep_timeout`` of wall time the gate expires (fault, not a hang).
* :class:`LockstepSchedule` -- lockstep mode: where the run ends (``stop_time``) and at
  which samples a set-point is due (``setpoint_period``), so that a scheduled set-point
  takes effect at exactly its simulated instant, run after run.
* :func:`make_plant` -- the configured :class:`~ptos_sim.plant.Plant` with a load torque
  that can change at run time (:class:`RuntimeLoad`).

The strategies built on these are :mod:`ptos_sim.realtime` and :mod:`ptos_sim.lockstep`;
the drive's reference stage (current limit, refusal of non-finite commands) is
:mod:`ptos_sim.command`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ptos_servo.validation import check_range, spec_field, validate_fields
from ptos_sim.params import PmsmConfig
from ptos_sim.plant import Plant

PLANTS: tuple[str, ...] = ("pmsm", "double_integrator")
MODES: tuple[str, ...] = ("realtime", "lockstep")

#: Simulator fault bits (reported in logs).
FAULT_COMMAND_TIMEOUT = 1
FAULT_LOCKSTEP_TIMEOUT = 2
FAULT_MULTIPLE_MASTERS = 4
FAULT_NAMES = {
    FAULT_COMMAND_TIMEOUT: "no i_q command within command_timeout: i_q* = 0",
    FAULT_LOCKSTEP_TIMEOUT: "lockstep: no command answered the last encoder sample; stepping with 0 A",
    FAULT_MULTIPLE_MASTERS: "more than one publisher on iq_command: i_q* = 0 (latched until the "
                            "simulator restarts)",
}


@dataclass(frozen=True)
class SimulatorSettings:
    """Simulator-node parameters (SI units), each defined once by its :func:`spec_field`.

    Attributes:
        plant: ``"pmsm"`` (model (22) with current loops) or ``"double_integrator"`` (1).
        mode: ``"realtime"`` (wall clock, latest command held) or ``"lockstep"``.
        period: encoder sample period = controller period T [s].
        motor_state_rate: MotorState publication rate [Hz] (at most 1/period).
        command_timeout: i_q* = 0 after this long without a valid command [s] (real time:
            node-clock time; lockstep: simulated time, see :class:`CommandHold`).
        lockstep_timeout: lockstep mode: wall time to wait for the answering command [s].
        last_words_timeout: how long the simulator's end waits until every subscriber has
            acknowledged every sample it published [s] (0: no wait; a recorded realtime run).
        lockstep_subscribers: lockstep mode: encoder subscribers (the controller, a
            recorder, ...) to discover before the first sample.
        lockstep_recorders: lockstep mode: recorders to discover on ``iq_command`` and
            ``controller_state`` too before the first sample (a lockstep run can be over
            before a late subscription).
        stop_time: lockstep mode: simulated time at which the run ends [s]: /clock shows it
            once more and no further sample is published (inf: never).
        setpoint_period: lockstep mode: a set-point is due at every multiple of this
            simulated time from t = 0 [s] (0: none); the encoder sample of that instant is
            published only once the simulator has seen that set-point arrive (or after
            ``lockstep_timeout``), so the controller steps with it at exactly that sample.
        current_limit: the drive's peak current [A]: every i_q* is clamped to
            [-current_limit, current_limit] before the plant sees it (both plants). Default
            2.7 A = 3 x the 60CB020C's rated 0.9 A, ASSUMED (the paper gives no peak).
    """

    plant: str = spec_field("pmsm", "pmsm (model (22) with current loops) | double_integrator (1)",
                            choices=PLANTS, read_only=True)
    mode: str = spec_field("realtime", "realtime (wall clock) | lockstep (publishes /clock)",
                           choices=MODES, read_only=True)
    period: float = spec_field(0.002, "encoder sample period (the controller's T)", "s",
                               low=1e-5, high=1.0, read_only=True)
    motor_state_rate: float = spec_field(100.0, "MotorState publication rate (at most 1/period)",
                                         "Hz", low=0.0, high=1e5, low_open=True, read_only=True)
    command_timeout: float = spec_field(
        0.02, "i_q* = 0 after this long without a valid command (lockstep: simulated time)", "s",
        low=0.0, high=10.0, low_open=True)
    lockstep_timeout: float = spec_field(0.5, "lockstep: wall time to wait for the answering command",
                                         "s", low=0.0, high=60.0, low_open=True)
    last_words_timeout: float = spec_field(
        0.0, "how long the simulator's end waits until every subscriber has acknowledged every "
        "encoder and motor_state sample (a sample a subscriber lost is sent again at the "
        "writer's next heartbeat, every 3 s; 0: no wait)", "s", low=0.0, high=60.0,
        read_only=True)
    lockstep_subscribers: int = spec_field(
        1, "lockstep: encoder subscribers to discover before t = 0", "1", low=1, high=100,
        read_only=True)
    lockstep_recorders: int = spec_field(
        0, "lockstep: recorders to discover on iq_command and controller_state before t = 0",
        "1", low=0, high=100, read_only=True)
    stop_time: float = spec_field(math.inf, "lockstep: simulated time at which the run ends "
                                  "(.inf: never)", "s", low=0.0, allow_inf=True, read_only=True)
    setpoint_period: float = spec_field(
        0.0, "lockstep: a set-point is due at every multiple of this simulated time (0: none); "
        "its sample waits for it", "s", low=0.0, high=1e6, read_only=True)
    current_limit: float = spec_field(
        2.7, "drive peak current: i_q* is clamped to +-current_limit "
        "(ASSUMED 3 x rated 0.9 A of the 60CB020C)", "A", low=0.0, high=100.0, low_open=True,
        read_only=True)

    def __post_init__(self) -> None:
        validate_fields(self)
        # derived bound: no more MotorState messages than encoder samples
        check_range("motor_state_rate", self.motor_state_rate, 0.0, 1.0 / self.period, low_open=True)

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

    def samples(self) -> int:
        """K, the samples a run that ends at ``stop_time`` publishes: k = 0 ... K - 1, K the
        first k that :meth:`ends` (ValueError without a stop_time)."""
        if self._stop_ns == math.inf:
            raise ValueError("a lockstep run without stop_time publishes samples until stopped")
        return -(-int(self._stop_ns) // self._period_ns)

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
