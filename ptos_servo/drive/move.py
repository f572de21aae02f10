"""One MoveTo goal followed sample by sample: start, settling, overshoot, peak speed, end.

Pure (no rclpy): the action server (:mod:`ptos_servo.nodes.move_action`) hands every
published :class:`~ptos_servo.drive.state.LoopOutput` with its sample stamp [s] to
:meth:`MoveTracker.sample` and turns what it returns into the action's feedback and result.

The move is the one ``ptos analyze`` sees (:mod:`ptos_servo.analysis.moves`): it starts at
the first sample whose set-point is the goal's target (y0 = that sample's position) and its
settling time is :func:`ptos_servo.core.metrics.settling_time` over the move's samples --
the time after the start from which |y - target| stays within the band, the band edge
crossing interpolated. Online "stays" cannot be known; the goal succeeds once the axis has
been inside the band for :data:`SETTLE_HOLD` of sample time, and the settling time reported
is then the metric over the samples so far: the same value ``ptos analyze`` gives on the
recorded run as long as the axis stays in the band until the next target. Band: the goal's
``settle_band`` [rad], or 2 % (:data:`~ptos_servo.core.metrics.BAND`) of |target - y0|.

The goal ends (:class:`MoveResult`) when it settles, when the drive faults (the fault named
with :data:`~ptos_servo.supervision.FAULT_NAMES`), when the drive stops (quick stop,
disabled), when the loop's set-point is no longer the target (someone else set one), at
its timeout (sample time since the start), or from outside: :meth:`MoveTracker.end`
(preempted by a new goal or a topic set-point, canceled). Times are sample stamps [s],
positions [rad], speeds [rad/s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ptos_servo.core.metrics import BAND, MIN_STEP, overshoot_percent, peak_speed, settling_time
from ptos_servo.drive.state import MODE_DISABLED, MODE_FAULT, MODE_QUICK_STOP, LoopOutput
from ptos_servo.supervision import describe_faults
from ptos_servo.validation import spec_field, validate_fields

#: MoveTo result error codes (the ERROR_* constants of ptos_msgs/action/MoveTo).
ERROR_NONE = 0
ERROR_PREEMPTED = 1
ERROR_CANCELED = 2
ERROR_FAULT = 3
ERROR_TIMEOUT = 4
ERROR_INVALID = 5
ERROR_NOT_ENABLED = 6

#: Timeout of a goal that gives none (timeout = 0) [s of sample time].
DEFAULT_TIMEOUT = 10.0
#: Time inside the band after which a move counts as settled [s of sample time]: 50 samples
#: at T = 2 ms, about half the paper's settling time of a 2 pi move.
SETTLE_HOLD = 0.1
#: Feedback interval [s of sample time] (50 Hz).
FEEDBACK_PERIOD = 0.02

_STOPPED = (MODE_QUICK_STOP, MODE_DISABLED)


@dataclass(frozen=True)
class MoveGoal:
    """A MoveTo goal (SI units); 0 in an optional field means "the default"."""

    target: float = spec_field(0.0, "position to move to", "rad", low=-math.inf, high=math.inf,
                               low_open=True, high_open=True)
    v_max: float = spec_field(0.0, "speed limit of this move (0: the controller's v_max)",
                              "rad/s", low=0.0, allow_inf=True)
    settle_band: float = spec_field(0.0, "half-width of the settling band (0: 2 % of the move)",
                                    "rad", low=0.0, high=math.inf, high_open=True)
    timeout: float = spec_field(0.0, "abort when not settled this long after the start "
                                "(0: DEFAULT_TIMEOUT)", "s", low=0.0, high=math.inf,
                                high_open=True)

    def __post_init__(self) -> None:
        if isinstance(self.v_max, float) and math.isnan(self.v_max):
            object.__setattr__(self, "v_max", 0.0)  # NaN: the controller's own, as 0
        validate_fields(self)

    @property
    def speed_limit(self) -> float | None:
        """The move's own v_max [rad/s], None: the controller's."""
        return self.v_max if self.v_max > 0.0 else None

    @property
    def time_limit(self) -> float:
        """The timeout in force [s]."""
        return self.timeout if self.timeout > 0.0 else DEFAULT_TIMEOUT


class Feedback(NamedTuple):
    """MoveTo feedback: position [rad], v_hat [rad/s], error r - y [rad], mode, elapsed [s]."""

    position: float
    velocity_estimate: float
    error: float
    mode: int
    elapsed: float


@dataclass(frozen=True)
class MoveResult:
    """MoveTo result: settling time [s] (NaN: not settled), overshoot [% of the move], peak
    |v_hat| [rad/s], the last position [rad]; error_code one of the ERROR_* constants."""

    success: bool
    final_position: float
    settling_time: float
    overshoot: float
    peak_speed: float
    error_code: int
    error_message: str


class MoveTracker:
    """Follows one goal whose target the loop has taken (``target``: the loop's, after the
    soft limits' clamping) from the next output on; see the module docstring."""

    def __init__(self, goal: MoveGoal, target: float, hold: float = SETTLE_HOLD) -> None:
        self.goal = goal
        self.target = float(target)
        self._hold = hold
        self._first: float | None = None  # stamp of the first output seen (timeout before start)
        self._start: float | None = None  # stamp of the move's first sample
        self._y0 = math.nan
        self._tol = math.nan
        self._band = BAND
        self._t: list[float] = []
        self._y: list[float] = []
        self._v: list[float] = []
        self._inside_since: float | None = None
        self._last_feedback = -math.inf
        self._last: LoopOutput | None = None
        self.result: MoveResult | None = None

    @property
    def started(self) -> bool:
        """True once the move's first sample was seen."""
        return self._start is not None

    @property
    def start(self) -> float | None:
        """Stamp of the move's first sample [s] (None before)."""
        return self._start

    # --- per output ----------------------------------------------------------------------
    def sample(self, out: LoopOutput, stamp: float) -> MoveResult | None:
        """Take one published output stamped ``stamp`` [s]; the result when the goal ends."""
        if self.result is not None:
            return self.result
        self._last = out
        if self._first is None:
            self._first = stamp
        if out.fault_bits or out.mode == MODE_FAULT:
            return self._finish(ERROR_FAULT, f"fault: {describe_faults(out.fault_bits)}")
        if out.mode in _STOPPED:
            return self._finish(ERROR_NOT_ENABLED, "the drive stopped (quick stop or disabled)")
        if out.setpoint != self.target:
            return self._finish(ERROR_PREEMPTED, f"the set-point changed to {out.setpoint} rad")
        if math.isfinite(out.position):
            if self._start is None:
                self._begin(out.position, stamp)
                if self.result is not None:
                    return self.result
            self._record(out, stamp)
            if self._inside_since is not None and stamp - self._inside_since >= self._hold - 1e-9:
                return self._finish(ERROR_NONE, "settled")
        begun = self._first if self._start is None else self._start
        if stamp - begun > self.goal.time_limit:
            return self._finish(ERROR_TIMEOUT,
                                f"not settled within the timeout of {self.goal.time_limit} s")
        return None

    def feedback(self, stamp: float) -> Feedback | None:
        """The feedback to send after the output stamped ``stamp`` [s], every
        FEEDBACK_PERIOD of sample time from the start (None: none due)."""
        out = self._last
        if out is None or self._start is None or stamp - self._last_feedback < FEEDBACK_PERIOD - 1e-9:
            return None
        self._last_feedback = stamp
        return Feedback(out.position, out.v_hat, self.target - out.position, out.mode,
                        stamp - self._start)

    def end(self, code: int, message: str) -> MoveResult:
        """End the goal from outside (preempted, canceled) with what was measured so far."""
        if self.result is None:
            self._finish(code, message)
        assert self.result is not None
        return self.result

    # --- the move ------------------------------------------------------------------------
    def _begin(self, y0: float, stamp: float) -> None:
        self._start, self._y0 = stamp, y0
        size = abs(self.target - y0)
        if size <= MIN_STEP:  # no move (ptos analyze starts none): there already
            self._t, self._y, self._v = [stamp], [y0], [0.0]
            self._finish(ERROR_NONE, f"already within {MIN_STEP} rad of the target")
            return
        band = self.goal.settle_band
        self._band = band / size if band > 0.0 else BAND
        self._tol = self._band * size  # as core.metrics.settling_time takes it

    def _record(self, out: LoopOutput, stamp: float) -> None:
        self._t.append(stamp)
        self._y.append(out.position)
        self._v.append(out.v_hat)
        if abs(out.position - self.target) > self._tol:
            self._inside_since = None
        elif self._inside_since is None:
            self._inside_since = stamp

    def _finish(self, code: int, message: str) -> MoveResult:
        last = self._last
        final = math.nan if last is None else last.position
        if self._y:
            final = self._y[-1]
        settled = overshoot = peak = math.nan
        if self._t and self._start is not None:
            t, y = np.asarray(self._t), np.asarray(self._y)
            if abs(self.target - self._y0) > MIN_STEP:
                settled = settling_time(t, y, self.target, self._y0, self._start, self._band)
                overshoot = overshoot_percent(t, y, self.target, self._y0, self._start)
            else:
                settled, overshoot = 0.0, 0.0
            peak = peak_speed(np.asarray(self._v))
        self.result = MoveResult(code == ERROR_NONE, final, settled, overshoot, peak, code, message)
        return self.result
