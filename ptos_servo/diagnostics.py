"""The health of a loop node and its ``/diagnostics`` status (pure, no rclpy).

The controller and the simulator each keep a :class:`LoopHealth` (what happened over the
last ``window`` = 1 s of wall time) and a :class:`FaultTimes` (each active fault with the
node-clock time it was first raised), and once a second publish the :class:`Status` that
:func:`drive_status` / :func:`simulator_status` make of them as a
``diagnostic_msgs/DiagnosticStatus`` (:mod:`ptos_servo.nodes.diagnostics` only converts).

Loop health over the window (times [s], currents [A]):

* samples: encoder samples received (controller) or published (simulator);
* sample period p99: the 99th percentile, nearest rank (the smallest interval that at
  least 99 % of the intervals do not exceed), of the intervals between consecutive samples;
* commands, late commands and command latency p99: a command's latency is the time from
  its encoder sample to the command (controller: from the sample's stamp to the command's
  publication on the system clock -- in lockstep, where the stamp is simulated time, from
  the sample's arrival; simulator: from publishing the sample to receiving the command
  that answers it, the loop's round trip); a command is *late* when its latency exceeds
  the sample period T (it answers after the next sample is due);
* current: the peak |i_q| and the fraction of commands at the limit (controller: |u| at
  u_max; simulator: clamped at current_limit); the margin is limit - peak |i_q|.

Levels (``diagnostic_msgs/DiagnosticStatus`` OK = 0, WARN = 1, ERROR = 2):

* **ERROR** when a fault is active: the controller's latched ``fault_bits`` (including
  NO_ENCODER before the first sample), the simulator's command or lockstep timeout. The
  message names the faults.
* **WARN**, with no fault, when one of these holds (the message lists them):
  late commands > ``LATE_WARN_FRACTION`` (1 %) of the commands, or sample period p99 >
  ``PERIOD_WARN_FACTOR`` (2) x T -- both judged in real time only (lockstep runs at
  whatever pace the nodes answer, by design); no sample in the window; the current at
  its limit for more than ``SATURATION_WARN_FRACTION`` (50 %) of the window's commands
  (controller: a PTOS move saturates for a fraction of a second by design, an axis
  saturated for most of a second is overloaded) or any command clamped at
  ``current_limit`` (simulator); encoder messages without the selected joint.
* **OK** otherwise; the message is the mode.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Iterable, Mapping, NamedTuple, Sequence

import numpy as np

from ptos_servo.core.modes import Mode

#: ``diagnostic_msgs/DiagnosticStatus`` levels.
OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}

#: The health window [s] and the publication period of /diagnostics [s].
WINDOW = 1.0
#: WARN when more than this fraction of the window's commands is late (real time).
LATE_WARN_FRACTION = 0.01
#: WARN when the sample period p99 exceeds this many sample periods (real time).
PERIOD_WARN_FACTOR = 2.0
#: WARN when more than this fraction of the window's commands is at the current limit.
SATURATION_WARN_FRACTION = 0.5

#: The mode shown before the controller's first output.
MODE_NOT_READY = -1
#: ControllerState.mode names (:class:`ptos_servo.core.modes.Mode`) and the one before it.
MODE_NAMES = {MODE_NOT_READY: "NOT_READY", **{int(mode): mode.name for mode in Mode}}


def p99(values: Sequence[float] | np.ndarray) -> float:
    """The 99th percentile of ``values`` by nearest rank: the value at rank ceil(0.99 n)
    of the sorted values (NaN for none)."""
    if len(values) == 0:
        return math.nan
    return float(np.percentile(np.asarray(values, dtype=float), 99.0, method="inverted_cdf"))


class Summary(NamedTuple):
    """What :class:`LoopHealth` saw over its window (times [s], currents [A])."""

    samples: int
    period_p99: float  # NaN with fewer than two samples
    commands: int
    late: int
    latency_p99: float  # NaN without commands
    peak_current: float  # max |i_q| of the commands, 0 without
    saturated: int  # commands at the current limit
    rejected: int  # encoder messages without the selected joint

    @property
    def late_fraction(self) -> float:
        """late / commands (0 without commands)."""
        return self.late / self.commands if self.commands else 0.0

    @property
    def saturated_fraction(self) -> float:
        """saturated / commands (0 without commands)."""
        return self.saturated / self.commands if self.commands else 0.0


class LoopHealth:
    """Samples and commands over the last ``window`` seconds of wall time.

    Args:
        period: the sample period T [s]: a command with a latency above it is late.
        window: the length of the window [s].
    """

    def __init__(self, period: float, window: float = WINDOW) -> None:
        self.period = float(period)
        self.window = float(window)
        self._samples: deque[float] = deque()
        self._commands: deque[tuple[float, float, float, bool]] = deque()  # t, latency, |i|, sat
        self._rejected: deque[float] = deque()

    def _prune(self, now: float) -> None:
        start = now - self.window
        for queue in (self._samples, self._rejected):
            while queue and queue[0] <= start:
                queue.popleft()
        commands = self._commands
        while commands and commands[0][0] <= start:
            commands.popleft()

    def sample(self, t: float) -> None:
        """An encoder sample received (published) at ``t`` [s]."""
        self._samples.append(t)
        if self._samples[0] <= t - self.window:
            self._prune(t)

    def rejected(self, t: float) -> None:
        """An encoder message at ``t`` [s] that was no sample (the joint absent)."""
        self._rejected.append(t)
        self._prune(t)

    def command(self, t: float, latency: float, current: float, saturated: bool) -> None:
        """A command of ``current`` [A] at ``t`` [s], ``latency`` [s] after its sample;
        ``saturated``: at the current limit."""
        self._commands.append((t, latency, abs(current), saturated))
        if self._commands[0][0] <= t - self.window:
            self._prune(t)

    def summary(self, now: float) -> Summary:
        """The window ending at ``now`` [s]."""
        self._prune(now)
        times = np.fromiter(self._samples, float, len(self._samples))
        commands = self._commands
        latencies = [c[1] for c in commands]
        return Summary(samples=len(times), period_p99=p99(np.diff(times)) if len(times) > 1 else math.nan,
                       commands=len(commands), late=sum(lat > self.period for lat in latencies),
                       latency_p99=p99(latencies),
                       peak_current=max((c[2] for c in commands), default=0.0),
                       saturated=sum(c[3] for c in commands), rejected=len(self._rejected))


class FaultTimes:
    """The active fault bits, each with the time [s] it was first raised (since it last
    cleared)."""

    def __init__(self) -> None:
        self._first: dict[int, float] = {}

    def update(self, bits: int, now: float) -> None:
        """The fault word now: a new bit is raised at ``now`` [s], a bit not set is forgotten."""
        first = self._first
        for bit in [b for b in first if not bits & b]:
            del first[bit]
        bit = 1
        while bit <= bits:
            if bits & bit and bit not in first:
                first[bit] = now
            bit <<= 1

    @property
    def active(self) -> dict[int, float]:
        """{bit: time first raised [s]} of the active faults, lowest bit first."""
        return dict(sorted(self._first.items()))


@dataclass(frozen=True)
class Status:
    """One ``diagnostic_msgs/DiagnosticStatus``: level (OK/WARN/ERROR), message, values."""

    level: int
    message: str
    values: tuple[tuple[str, str], ...]


def _number(value: float, scale: float = 1.0, digits: int = 4) -> str:
    return "nan" if not math.isfinite(value) else f"{value * scale:.{digits}g}"


def loop_values(summary: Summary) -> list[tuple[str, str]]:
    """The key/values of a window's loop health (times in ms)."""
    return [("samples (last 1 s)", str(summary.samples)),
            ("sample period p99 [ms]", _number(summary.period_p99, 1e3)),
            ("commands (last 1 s)", str(summary.commands)),
            ("late commands (latency > T)", str(summary.late)),
            ("command latency p99 [ms]", _number(summary.latency_p99, 1e3))]


def fault_values(active: Mapping[int, float], names: Mapping[int, str]) -> list[tuple[str, str]]:
    """One key/value per active fault: its name, and when it was first raised."""
    return [(f"fault: {names.get(bit, f'bit {bit}')}", f"first raised at t = {t:.3f} s")
            for bit, t in active.items()]


def timing_warnings(summary: Summary, period: float, realtime: bool) -> list[str]:
    """The WARN reasons of the loop timing (see the module docstring)."""
    out = []
    if summary.samples == 0:
        out.append("no encoder sample in the last second")
    if realtime and summary.late_fraction > LATE_WARN_FRACTION:
        out.append(f"{summary.late} of {summary.commands} commands late")
    if realtime and summary.period_p99 > PERIOD_WARN_FACTOR * period:
        out.append(f"sample period p99 {summary.period_p99 * 1e3:.3g} ms > "
                   f"{PERIOD_WARN_FACTOR:g} T")
    if summary.rejected:
        out.append(f"{summary.rejected} encoder messages without the selected joint")
    return out


def judge(active: Mapping[int, float], names: Mapping[int, str], warnings: Iterable[str],
          ok_message: str) -> tuple[int, str]:
    """(level, message): ERROR naming the active faults, else WARN listing the warnings,
    else OK with ``ok_message``."""
    if active:
        return ERROR, "FAULT: " + ", ".join(names.get(b, f"bit {b}") for b in active)
    listed = list(warnings)
    if listed:
        return WARN, "; ".join(listed)
    return OK, ok_message


def drive_status(*, mode: int, faults: FaultTimes, summary: Summary, names: Mapping[int, str],
                 period: float, realtime: bool, d_hat: float, u_max: float,
                 current_limit: float, position: float, target: float,
                 joint: str) -> Status:
    """The controller's status (rules in the module docstring).

    Args:
        mode: ControllerState.mode of the last output.
        faults: the latched fault bits with their first times (node clock).
        summary: the loop health of the last second.
        names: the fault bits' names.
        period: T [s]. realtime: judge the timing (not in lockstep).
        d_hat: the disturbance estimate [A] of (10)/(23). u_max, current_limit: [A].
        position, target: y and r [rad] of the last output. joint: the encoder joint.
    """
    mode_name = MODE_NAMES.get(mode, str(mode))
    warnings = timing_warnings(summary, period, realtime)
    if summary.saturated_fraction > SATURATION_WARN_FRACTION:
        warnings.append(f"current at u_max in {summary.saturated_fraction:.0%} of the commands")
    active = faults.active
    level, message = judge(active, names, warnings, mode_name)
    values = [("mode", mode_name), ("encoder joint", joint or "(first)"),
              *fault_values(active, names), *loop_values(summary),
              ("disturbance estimate d_hat [A]", _number(d_hat)),
              ("peak |i_q| [A]", _number(summary.peak_current)),
              ("current margin to u_max [A]", _number(u_max - summary.peak_current)),
              ("current margin to current_limit [A]", _number(current_limit - summary.peak_current)),
              ("commands at u_max [%]", _number(100.0 * summary.saturated_fraction, digits=3)),
              ("position [rad]", _number(position, digits=7)),
              ("target [rad]", _number(target, digits=7))]
    return Status(level, message, tuple(values))


def simulator_status(*, mode: str, plant: str, faults: FaultTimes, summary: Summary,
                     names: Mapping[int, str], period: float, iq_ref: float,
                     current_limit: float, disturbance: float, load_torque: float,
                     clamped_total: int, rejected_total: int) -> Status:
    """The simulator's status (rules in the module docstring).

    Args:
        mode: realtime | lockstep. plant: the plant's name.
        faults: the simulator's active faults (command or lockstep timeout).
        summary: the window: samples published, commands received (latency: round trip).
        period: the sample period [s]. iq_ref: the applied reference [A].
        current_limit: the drive's peak current [A]. disturbance: the true lumped
            disturbance -(k_b omega + T_L)/k_t [A]. load_torque: T_L [N m].
        clamped_total, rejected_total: commands clamped / refused since the start.
    """
    warnings = timing_warnings(summary, period, mode == "realtime")
    if summary.saturated:
        warnings.append(f"{summary.saturated} commands clamped at current_limit")
    active = faults.active
    level, message = judge(active, names, warnings, f"{mode}, {plant}")
    values = [("mode", mode), ("plant", plant), *fault_values(active, names),
              *loop_values(summary),
              ("applied i_q* [A]", _number(iq_ref)),
              ("current limit margin [A]", _number(current_limit - summary.peak_current)),
              ("disturbance (true) [A]", _number(disturbance)),
              ("load torque [N m]", _number(load_torque)),
              ("commands clamped (total)", str(clamped_total)),
              ("commands refused (total)", str(rejected_total))]
    return Status(level, message, tuple(values))
