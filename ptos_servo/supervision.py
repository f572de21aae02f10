"""Safety supervision of the position controller: encoder validity, timeouts, set-points.

Pure logic (no rclpy) used by :mod:`ptos_servo.nodes.controller` and the simulator node:

* :class:`SupervisionParams` -- the node-level safety parameters (trigger mode, encoder
  timeout, position limits, the largest plausible speed).
* :class:`EncoderSupervisor` -- classifies every encoder sample (non-finite value, or a jump
  no motor can make: |y_k - y_last_good| > max_speed * max(t_k - t_last_good, T)) and detects
  an encoder timeout (no sample for longer than ``encoder_timeout``).
* :func:`setpoint_rejection` -- why a set-point must be rejected (non-finite, outside the
  position limits), or None.
* :class:`FaultEdges` -- turns a fault-bit word into raised / cleared edges so a node logs
  each fault once and its recovery once.

Fault bits are the ptos_msgs ControllerState constants. Times in s, positions in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ptos_servo.errors import ParameterError
from ptos_servo.validation import check_range

#: ControllerState.fault_bits constants.
FAULT_NONE = 0
FAULT_ENCODER_TIMEOUT = 1
FAULT_ENCODER_NONFINITE = 2
FAULT_ENCODER_JUMP = 4

FAULT_NAMES = {
    FAULT_ENCODER_TIMEOUT: "encoder timeout",
    FAULT_ENCODER_NONFINITE: "non-finite encoder value",
    FAULT_ENCODER_JUMP: "impossible encoder jump",
}

#: Trigger modes: ``sample`` steps once per encoder sample (as a drive's encoder interrupt),
#: ``timer`` steps on the node's own 1/T timer with the latest sample.
TRIGGERS: tuple[str, ...] = ("sample", "timer")


@dataclass(frozen=True)
class SupervisionParams:
    """Safety parameters of the controller node (SI units).

    Attributes:
        trigger: ``"sample"`` or ``"timer"`` (see :data:`TRIGGERS`).
        encoder_timeout: longest gap between encoder samples before FAULT [s]; 10
            samples by default (a Python node on a busy machine stalls for several ms).
        position_min: lowest accepted set-point [rad].
        position_max: highest accepted set-point [rad].
        max_speed: largest speed the motor can reach [rad/s]; a sample implying more is a
            jump fault (the 60CB020C is rated 3000 rpm = 314 rad/s).
        hold_on_start: before the first set-point, hold the position of the first valid
            encoder sample (a drive's "servo on": a loaded axis does not drift away while
            it waits for a target); False: command 0 A (IDLE) until the first set-point.
    """

    trigger: str = "sample"
    encoder_timeout: float = 0.02
    position_min: float = -1000.0
    position_max: float = 1000.0
    max_speed: float = 1000.0
    hold_on_start: bool = True

    def __post_init__(self) -> None:
        if self.trigger not in TRIGGERS:
            raise ParameterError(f"trigger = {self.trigger!r} is outside the allowed values {TRIGGERS}")
        check_range("encoder_timeout", self.encoder_timeout, 0.0, 10.0, low_open=True)
        check_range("max_speed", self.max_speed, 0.0, 1e5, low_open=True)
        if not isinstance(self.hold_on_start, bool):
            raise ParameterError(f"hold_on_start = {self.hold_on_start!r} must be true or false")
        for name in ("position_min", "position_max"):
            check_range(name, getattr(self, name), -1e6, 1e6, low_open=True)
        if not self.position_min < self.position_max:
            raise ParameterError(
                f"position_min = {self.position_min!r} must be below position_max = {self.position_max!r}"
            )


def setpoint_rejection(r: float, params: SupervisionParams) -> str | None:
    """The reason to reject set-point ``r`` [rad], or None when it is acceptable."""
    if not math.isfinite(r):
        return f"set-point {r!r} is not finite"
    if not params.position_min <= r <= params.position_max:
        return (f"set-point {r!r} rad is outside the position limits "
                f"[{params.position_min}, {params.position_max}] rad")
    return None


class EncoderSupervisor:
    """Validity of encoder samples and encoder timeout.

    Args:
        params: safety parameters.
        period: nominal sample period T [s] (the smallest interval a jump is judged over).
    """

    def __init__(self, params: SupervisionParams, period: float) -> None:
        self.params = params
        self.period = float(period)
        self._good_y: float | None = None
        self._good_t = 0.0
        self._received: float | None = None

    def sample(self, y: float, stamp: float, now: float) -> int:
        """Classify the sample y [rad] taken at ``stamp`` and received at ``now`` [s].

        Returns FAULT_ENCODER_NONFINITE, FAULT_ENCODER_JUMP or FAULT_NONE. A bad sample does
        not become the reference for the next jump check, so a single glitch faults only its
        own sample while a real (if surprising) move is accepted once enough time passed.
        """
        self._received = now
        if not math.isfinite(y):
            return FAULT_ENCODER_NONFINITE
        if self._good_y is not None:
            dt = max(stamp - self._good_t, self.period)
            if abs(y - self._good_y) > self.params.max_speed * dt:
                return FAULT_ENCODER_JUMP
        self._good_y, self._good_t = y, stamp
        return FAULT_NONE

    def timed_out(self, now: float) -> bool:
        """True when samples have arrived before but none for longer than the timeout."""
        return self._received is not None and now - self._received > self.params.encoder_timeout

    def forget(self) -> None:
        """Drop the jump reference (e.g. after a timeout the axis may have moved freely)."""
        self._good_y = None


class FaultEdges:
    """Remembers the active fault bits; :meth:`update` reports which were raised/cleared."""

    def __init__(self) -> None:
        self.active = FAULT_NONE

    def update(self, bits: int) -> tuple[int, int]:
        """Set the active bits; return (newly raised, newly cleared)."""
        raised, cleared = bits & ~self.active, self.active & ~bits
        self.active = bits
        return raised, cleared

    def report(self, bits: int, logger, names: dict[int, str] | None = None,
               consequence: str = "") -> None:
        """:meth:`update`, then log each raised fault once (error) and each cleared one (info);
        ``logger`` has ``error`` and ``info`` methods (an rclpy logger)."""
        raised, cleared = self.update(bits)
        if raised:
            logger.error(f"FAULT: {describe_faults(raised, names or FAULT_NAMES)}{consequence}")
        if cleared:
            logger.info(f"fault cleared: {describe_faults(cleared, names or FAULT_NAMES)}")


def describe_faults(bits: int, names: dict[int, str] = FAULT_NAMES) -> str:
    """Human-readable list of the set bits, e.g. ``"encoder timeout, impossible encoder jump"``."""
    return ", ".join(name for bit, name in names.items() if bits & bit) or "none"
