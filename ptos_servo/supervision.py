"""Safety supervision of the position controller: parameters, fault bits, sample checks.

Pure logic (no rclpy) used by :mod:`ptos_servo.drive` (the controller's control loop) and the
simulator node:

* :class:`SupervisionParams` -- the node-level safety parameters (trigger mode, encoder
  timeout, position limits, the largest plausible speed, following-error window, stall
  detection, quick stop, log rate), each declared once with
  :func:`~ptos_servo.validation.spec_field`.
* :class:`EncoderSupervisor` -- classifies every encoder sample (non-finite value, a stamp
  not after the previous one, or a jump no motor can make:
  |y_k - y_last_good| > max_speed * max(t_k - t_last_good, T)) and detects an encoder
  timeout (no sample for longer than ``encoder_timeout``).
* :func:`setpoint_rejection` -- why a set-point must be rejected (non-finite), or None;
  :func:`clamp_to_limits` -- a target limited to [position_min, position_max].
* :class:`FaultEdges` -- turns a fault-bit word into raised / cleared edges so a node logs
  each fault once and its recovery once.

Fault bits are the ptos_msgs ControllerState constants (a test checks they are equal).
Times in s, positions in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ptos_servo.errors import ParameterError
from ptos_servo.validation import spec_field, validate_fields

#: ControllerState.fault_bits constants.
FAULT_NONE = 0
FAULT_ENCODER_TIMEOUT = 1
FAULT_ENCODER_NONFINITE = 2
FAULT_ENCODER_JUMP = 4
FAULT_ENCODER_STAMP = 8
FAULT_MULTIPLE_SOURCES = 16
FAULT_FOLLOWING_ERROR = 32
FAULT_STALL = 64
FAULT_NO_ENCODER = 128
FAULT_SAMPLE_RATE = 256

FAULT_NAMES = {
    FAULT_ENCODER_TIMEOUT: "encoder timeout",
    FAULT_ENCODER_NONFINITE: "non-finite encoder value",
    FAULT_ENCODER_JUMP: "impossible encoder jump",
    FAULT_ENCODER_STAMP: "encoder stamp not after the previous sample's",
    FAULT_MULTIPLE_SOURCES: "more than one publisher on the encoder topic",
    FAULT_FOLLOWING_ERROR: "following error outside its window",
    FAULT_STALL: "stall: current saturated while the encoder does not move",
    FAULT_NO_ENCODER: "no encoder sample since start",
    FAULT_SAMPLE_RATE: "encoder sample rate off 1/T",
}

#: Trigger modes: ``sample`` steps once per encoder sample (as a drive's encoder interrupt),
#: ``timer`` steps on the node's own 1/T timer with the latest sample.
TRIGGERS: tuple[str, ...] = ("sample", "timer")


@dataclass(frozen=True)
class SupervisionParams:
    """Safety parameters of the controller node (SI units); see each field's description.

    encoder_timeout: 10 samples by default (a Python node on a busy machine stalls for
    several ms). max_speed: the 60CB020C is rated 3000 rpm = 314 rad/s. The defaults of the
    following-error window and the stall detection never trip on the paper's runs (Table 2,
    Fig. 9-14, loads up to rated, the controller's b off by +-25 %; a test checks it).
    """

    trigger: str = spec_field(
        "sample", "sample: one step per encoder sample | timer: own 1/T timer",
        choices=TRIGGERS, read_only=True)
    encoder_timeout: float = spec_field(
        0.02, "no encoder sample for longer than this: FAULT (latched), 0 A", "s",
        low=0.0, high=10.0, low_open=True)
    position_min: float = spec_field(
        -1000.0, "soft limit: targets below are clamped to it", "rad", low=-1e6, high=1e6)
    position_max: float = spec_field(
        1000.0, "soft limit: targets above are clamped to it", "rad", low=-1e6, high=1e6)
    max_speed: float = spec_field(
        1000.0, "largest speed the motor can reach; a larger encoder jump is a fault",
        "rad/s", low=0.0, high=1e5, low_open=True)
    hold_on_start: bool = spec_field(
        True, "before the first set-point: true = hold the first sample's position, "
        "false = command 0 A")
    following_error_window: float = spec_field(
        1.0, "largest |y - y_model| of the nominal model (b, driven by u + d_hat) before "
        "FAULT; .inf disables", "rad", low=0.0, high=math.inf, low_open=True, allow_inf=True)
    following_model_bandwidth: float = spec_field(
        30.0, "correction bandwidth omega_f of the nominal model (slow drift is followed, "
        "sudden departures are not)", "rad/s", low=0.0, high=1000.0, low_open=True)
    stall_time: float = spec_field(
        0.2, "|u| at u_max while the encoder moves less than stall_motion for this long: "
        "FAULT", "s", low=0.0, high=60.0, low_open=True)
    stall_motion: float = spec_field(
        0.01, "motion that proves the axis is not stalled", "rad",
        low=0.0, high=100.0, low_open=True)
    sample_rate_tolerance: float = spec_field(
        0.5, "the median of the last sample_rate_window encoder intervals off T by more than "
        "this fraction of T: FAULT (the rate named); .inf disables", "1", low=0.0,
        high=math.inf, low_open=True, allow_inf=True)
    sample_rate_window: int = spec_field(
        100, "encoder intervals whose median is the measured sample period", "samples",
        low=3, high=100_000)
    quick_stop_time: float = spec_field(
        1.0, "longest quick stop (brake to rest under control), then 0 A", "s",
        low=0.0, high=60.0, low_open=True)
    standstill_speed: float = spec_field(
        0.5, "|v_hat| below this (with |e| <= y_l) ends a quick stop", "rad/s",
        low=0.0, high=1e3, low_open=True)
    log_interval: float = spec_field(
        1.0, "repeated log lines (set-points, clamps, refusals): at most 5 per interval",
        "s", low=0.0, high=3600.0)
    setpoint_period: float = spec_field(
        0.0, "lockstep: a set-point is due at every multiple of this simulated time (0: none); "
        "the sample at that instant waits for it (at most 5 s of wall time)", "s",
        low=0.0, high=1e6, read_only=True)

    def __post_init__(self) -> None:
        validate_fields(self)
        if not self.position_min < self.position_max:
            raise ParameterError(
                f"position_min = {self.position_min!r} must be below position_max = {self.position_max!r}"
            )


def setpoint_rejection(r: float, params: SupervisionParams) -> str | None:
    """The reason to reject set-point ``r`` [rad] (non-finite), or None when it is usable;
    a finite one outside the soft limits is clamped (:func:`clamp_to_limits`)."""
    if not math.isfinite(r):
        return f"set-point {r!r} is not finite"
    return None


def clamp_to_limits(r: float, params: SupervisionParams) -> float:
    """``r`` [rad] limited to [position_min, position_max]."""
    return min(max(r, params.position_min), params.position_max)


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
        self._stamp: float | None = None
        self._received: float | None = None

    def sample(self, y: float, stamp: float, now: float) -> int:
        """Classify the sample y [rad] taken at ``stamp`` and received at ``now`` [s].

        Returns FAULT_ENCODER_NONFINITE, FAULT_ENCODER_STAMP (not after the previous
        sample's stamp: backwards or repeated), FAULT_ENCODER_JUMP or FAULT_NONE. A bad
        sample does not become the reference for the next jump check, so a single glitch
        is classified as a fault only for its own sample (the control loop latches it).
        """
        self._received = now
        if not math.isfinite(y):
            return FAULT_ENCODER_NONFINITE
        previous, self._stamp = self._stamp, stamp
        if previous is not None and not stamp > previous:
            return FAULT_ENCODER_STAMP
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
        """Drop the jump and stamp references (e.g. after a timeout the axis may have moved
        freely, or the source restarted its clock)."""
        self._good_y = None
        self._stamp = None

    @property
    def received(self) -> float | None:
        """Arrival time of the last sample [s], None before the first."""
        return self._received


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
