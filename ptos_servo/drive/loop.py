"""The control loop of the servo drive: one controller sample, pure (no rclpy).

:class:`ControlLoop` owns everything between an encoder sample and the command answering
it; the controller node only converts messages and times and calls it:

* :meth:`ControlLoop.receive` / :meth:`~ControlLoop.cycle` (or :meth:`~ControlLoop.on_sample`,
  both at once) -- classify a sample (non-finite, stamp not increasing, impossible jump,
  more than one encoder source), check following error and stall, and step the PTOS law
  (:class:`~ptos_servo.core.controller.PtosController`) or command 0 A;
* :meth:`~ControlLoop.watchdog` -- every T: the encoder timeout (a latched FAULT, 0 A
  every T), the NO_ENCODER fault shown before the first sample, the quick stop's bound;
* :meth:`~ControlLoop.setpoint` -- a new target: non-finite ones rejected, outside
  [position_min, position_max] clamped (a warning); ignored while not ENABLED;
* :meth:`~ControlLoop.reset_fault` -- leave FAULT (or DISABLED) when the cause is gone:
  the axis then holds where it is;
* :meth:`~ControlLoop.disable` -- servo off at once (DISABLED, no braking; the lifecycle's
  inactive state);
* :meth:`~ControlLoop.quick_stop` -- brake to rest under control, then 0 A (DISABLED):
  target := y + sign(v_hat) f_p^-1(|v_hat|), the stopping point of the PTOS braking curve
  (4) ((|v_hat| + J_p)^2 / (2 b alpha u_max) at speed, about the v_hat |v_hat| /
  (2 b alpha u_max) of a braking at alpha u_max; :func:`stopping_distance`), bounded by
  ``quick_stop_time``.

Faults latch (see :mod:`ptos_servo.drive.state`): 0 A at once, the fault bits kept until
:meth:`reset_fault`. Times [s] are the node clock's; positions [rad], currents [A].
"""

from __future__ import annotations

import math

from ptos_servo.core.controller import ControlOutput, PtosController
from ptos_servo.core.observer import SampleTiming, input_motion
from ptos_servo.core.params import PtosParams
from ptos_servo.drive.command_log import CommandLog
from ptos_servo.drive.monitors import FollowingErrorMonitor, SampleRateMonitor, StallMonitor
from ptos_servo.drive.ratelimit import Logger, NullLogger, RateLimitedLog
from ptos_servo.drive.state import (MODE_DISABLED, MODE_FAULT, MODE_IDLE, MODE_QUICK_STOP,
                                    DriveState, LoopOutput, stopping_point)
from ptos_servo.supervision import (FAULT_ENCODER_NONFINITE, FAULT_ENCODER_STAMP,
                                    FAULT_ENCODER_TIMEOUT, FAULT_FOLLOWING_ERROR,
                                    FAULT_MULTIPLE_SOURCES, FAULT_NO_ENCODER, FAULT_NONE,
                                    FAULT_SAMPLE_RATE, FAULT_STALL, EncoderSupervisor, FaultEdges,
                                    SupervisionParams, clamp_to_limits, describe_faults,
                                    setpoint_rejection)

_NAN = math.nan
_new = tuple.__new__
_ENABLED = DriveState.ENABLED
#: consecutive samples at rest that end a quick stop
REST_SAMPLES = 5
#: valid samples fed to the observer during a fault after which its estimates are trusted
FED_SAMPLES = 20


class ControlLoop:
    """The drive around one :class:`PtosController`.

    Args:
        params: the PTOS design.
        supervision: the safety parameters.
        now: the start time [s] (the NO_ENCODER fault is shown encoder_timeout later).
        logger: where log lines go (an rclpy logger); repeated lines are rate-limited.
    """

    def __init__(self, params: PtosParams, supervision: SupervisionParams, now: float,
                 logger: Logger | None = None) -> None:
        self._controller = PtosController(params)
        self._checker = EncoderSupervisor(supervision, params.T)
        self._following = FollowingErrorMonitor(params.b, supervision.following_model_bandwidth)
        self._stall = StallMonitor(params.u_max, supervision.stall_time, supervision.stall_motion)
        self._rate = SampleRateMonitor(params.T, supervision.sample_rate_tolerance,
                                       supervision.sample_rate_window)
        self._params, self._sup = params, supervision
        self._window = supervision.following_error_window
        self._log = RateLimitedLog(logger or NullLogger(), supervision.log_interval)
        self._edges = FaultEdges()
        self._state = DriveState.NOT_READY
        self._start = float(now)
        self._target: float | None = None
        self._faults = FAULT_NONE
        self._sources = 1
        self._sample: tuple[float, float, int] | None = None  # y, stamp, bits
        self._last_bits = FAULT_NONE
        self._rearm = False
        self._u_held = 0.0
        self._v_hat = 0.0
        self._stop_deadline = math.inf
        self._at_rest = 0
        self._fed = 0
        self._dt = params.T
        self._interval_start = 0.0  # stamp the last sample's interval starts at [s]
        self._sent = CommandLog(params.input_delay)  # for the measured sample timing

    # --- state -------------------------------------------------------------------------
    @property
    def state(self) -> DriveState:
        """The drive state."""
        return self._state

    @property
    def faults(self) -> int:
        """The latched fault bits."""
        return self._faults

    @property
    def target(self) -> float | None:
        """The target r [rad] in use, None before the first."""
        return self._target

    @property
    def following_error(self) -> float:
        """y - y_model of the last sample [rad] (see :mod:`ptos_servo.drive.monitors`)."""
        return self._following.last_error

    @property
    def has_sample(self) -> bool:
        """True once a sample was received."""
        return self._sample is not None

    @property
    def controller(self) -> PtosController:
        """The PTOS law (read its parameters and observer; do not step it)."""
        return self._controller

    def configure(self, params: PtosParams | None = None,
                  supervision: SupervisionParams | None = None, now: float = 0.0) -> None:
        """Apply new parameters between two cycles; a target outside new soft limits is
        clamped to them (the axis brakes to the limit)."""
        if params is not None:
            self._controller.set_params(params)
            self._params = params
            self._sent.input_delay = params.input_delay
        if supervision is not None:
            self._sup = supervision
            self._checker.params = supervision
            self._log.interval = supervision.log_interval
            if self._target is not None:
                self._target = self._clamped(self._target, now)
        p, s = self._params, self._sup
        self._window = s.following_error_window
        self._following.configure(p.b, s.following_model_bandwidth)
        self._stall.configure(p.u_max, s.stall_time, s.stall_motion)
        rate = self._rate
        if (rate.period, rate.tolerance, rate.window) != (p.T, s.sample_rate_tolerance,
                                                          s.sample_rate_window):
            rate.configure(p.T, s.sample_rate_tolerance, s.sample_rate_window)

    def set_sources(self, count: int) -> None:
        """The number of publishers on the encoder topic (more than one is a fault; none
        is a cause that persists: a reset is refused)."""
        self._sources = int(count)

    # --- inputs ------------------------------------------------------------------------
    def setpoint(self, r: float, now: float) -> float | None:
        """A new target r [rad]; returns the target in use afterwards (None: none yet).

        Non-finite: rejected (previous target kept). Outside the soft limits: clamped to
        the nearer limit, with a warning. Not ENABLED (fault, quick stop, disabled): ignored
        -- nothing moves before a reset. Log lines are rate-limited.
        """
        reason = setpoint_rejection(r, self._sup)
        if reason is not None:
            kept = "none" if self._target is None else f"{self._target} rad"
            self._log.say("rejected", "warning", f"rejected: {reason}; keeping target {kept}", now)
            return self._target
        if self._state not in (DriveState.ENABLED, DriveState.NOT_READY):
            self._log.say("ignored", "warning",
                          f"set-point {r} rad ignored in state {self._state.name}", now)
            return self._target
        self._target = self._clamped(float(r), now)
        self._log.say("target", "info", f"target {self._target} rad", now)
        return self._target

    def _clamped(self, r: float, now: float) -> float:
        limited = clamp_to_limits(r, self._sup)
        if limited != r:
            self._log.say("clamped", "warning",
                          f"target {r} rad is outside the soft limits [{self._sup.position_min}, "
                          f"{self._sup.position_max}] rad: clamped to {limited} rad", now)
        return limited

    def receive(self, y: float, stamp: float, now: float) -> None:
        """Classify an encoder sample y [rad] stamped ``stamp``, received at ``now`` [s]."""
        bits = self._checker.sample(y, stamp, now)
        if self._sources > 1:
            bits |= FAULT_MULTIPLE_SOURCES
        previous = self._sample
        # the interval the model is propagated over (T for a first or out-of-order sample)
        dt = stamp - previous[1] if previous is not None and not bits else 0.0
        valid = 0.0 < dt <= self._sup.encoder_timeout
        if valid and previous is not None and not previous[2]:
            rate = self._rate.off_rate(dt)
            if rate is not None:
                bits |= FAULT_SAMPLE_RATE
                if not self._faults & FAULT_SAMPLE_RATE:
                    self._log.logger.error(
                        f"encoder sample rate {rate:.4g} Hz (the median of the last "
                        f"{self._rate.window} intervals, {1e3 / rate:.4g} ms): T = "
                        f"{self._params.T * 1e3:.4g} ms wants {1.0 / self._params.T:.4g} Hz "
                        f"+-{100 * self._sup.sample_rate_tolerance:g} %")
        self._dt = dt if valid else self._params.T
        self._interval_start = previous[1] if valid and previous is not None else stamp - self._dt
        self._sample = (y, stamp, bits)
        self._last_bits = bits

    def commanded(self, latency: float, u: float) -> None:
        """A command u [A] was sent ``latency`` [s] after the last sample's stamp (the
        controller's measurement at its publication; 0 in lockstep, where the plant waits),
        for the measured sample timing (:mod:`ptos_servo.drive.command_log`)."""
        if self._sample is not None:
            self._sent.sent(self._sample[1], latency, u)

    def _timing(self) -> SampleTiming | None:
        """The last sample's measured timing (its interval, the commands as they acted over
        it, the lead, at most T), or None (``sample_timing`` nominal)."""
        if self._params.sample_timing != "measured":
            return None
        return self._sent.timing(self._interval_start, self._dt, self._params.T)

    def on_sample(self, y: float, stamp: float, now: float) -> LoopOutput:
        """:meth:`receive` and :meth:`cycle` (the sample trigger)."""
        self.receive(y, stamp, now)
        return self.cycle(now)

    # --- the cycle ---------------------------------------------------------------------
    def cycle(self, now: float) -> LoopOutput:
        """One control step on the last received sample (call :meth:`receive` first)."""
        assert self._sample is not None, "cycle() before the first sample"
        y, _stamp, bits = self._sample
        target = self._target
        if not bits and self._state is _ENABLED and not self._rearm and target is not None:
            # the hot path: enabled, a valid sample, a target
            timing = self._timing()
            fault = self._supervise(y, now, timing)
            if fault:
                return self._zero(y, now)
            out = self._controller.step(y, target, timing)
            self._following.advance(out.u_applied, out.d_hat)
            self._u_held, self._v_hat = out.u_applied, out.v_hat
            return _new(LoopOutput, (out.u_applied, out.u_unsaturated, out.e, out.v_hat,
                                     out.d_hat, int(out.mode), FAULT_NONE, target, y, True))
        return self._cycle(y, bits, now)

    def _supervise(self, y: float, now: float, timing: SampleTiming | None = None) -> int:
        """This sample against what the commanded motion allows: following error (its model
        driven by the commands as they acted, with measured timing), stall.
        Raises (latches) and returns the fault bit, or 0."""
        if timing is None and self._params.input_delay > 0.0:  # nominal, the commands delayed
            timing = self._controller.acting_timing()
        motion = None if timing is None else input_motion(self._params.b, timing)[:2]
        e = self._following.error(y, self._dt, motion)
        if e > self._window or e < -self._window:
            self._raise(FAULT_FOLLOWING_ERROR, now)
            return FAULT_FOLLOWING_ERROR
        if self._stall.stalled(y, self._u_held, now):
            self._raise(FAULT_STALL, now)
            return FAULT_STALL
        return FAULT_NONE

    def _cycle(self, y: float, bits: int, now: float) -> LoopOutput:
        """Every case of :meth:`cycle` (the hot path repeats the ENABLED branch)."""
        if bits:
            self._raise(bits, now)
        state = self._state
        if state is DriveState.NOT_READY:  # the first valid sample
            self._edges.report(FAULT_NONE, self._log.logger)  # NO_ENCODER cleared
            self._state = state = DriveState.ENABLED
            self._restart(y)
            self._rearm = self._target is None
        if state is DriveState.FAULT or state is DriveState.DISABLED:
            return self._zero(y, now)
        if self._rearm:  # first sample without a target, or after a reset: hold here
            self._rearm = False
            self._resume(y)
            if self._sup.hold_on_start or self._target is not None:
                self._target = y
                self._log.say("hold", "info", f"holding {y} rad until a set-point arrives", now)
            else:
                return self._idle(y)
        elif self._target is None:  # hold_on_start false and no set-point yet
            return self._idle(y)
        timing = self._timing()
        if self._supervise(y, now, timing):
            return self._zero(y, now)
        if state is DriveState.QUICK_STOP and self._stop_finished(now):
            return self._zero(y, now)
        out = self._controller.step(y, self._target, timing)
        self._following.advance(out.u_applied, out.d_hat)
        self._u_held, self._v_hat = out.u_applied, out.v_hat
        mode = MODE_QUICK_STOP if state is DriveState.QUICK_STOP else int(out.mode)
        if state is DriveState.QUICK_STOP:
            at_rest = abs(out.v_hat) < self._sup.standstill_speed and abs(out.e) <= self._params.y_l
            self._at_rest = self._at_rest + 1 if at_rest else 0
        return self._output(out, mode, y, True)

    def watchdog(self, now: float) -> LoopOutput | None:
        """Every T: an output to publish when no sample drives the loop, else None.

        After a first sample and no new one for ``encoder_timeout``: FAULT_ENCODER_TIMEOUT
        (latched), 0 A every call. Before any sample, from ``encoder_timeout`` after the
        start: the NO_ENCODER fault on controller_state only (no command: a motor that was
        never commanded keeps its holding brake). A quick stop past its bound ends here too.
        """
        timeout = self._sup.encoder_timeout
        received = self._checker.received
        if received is None:
            if now - self._start <= timeout:
                return None
            self._edges.report(FAULT_NO_ENCODER, self._log.logger, consequence=": 0 A")
            return LoopOutput(0.0, 0.0, _NAN, 0.0, 0.0, MODE_FAULT, FAULT_NO_ENCODER,
                              self._setpoint(), _NAN, False)
        if now - received <= timeout:
            if self._state is DriveState.QUICK_STOP and now >= self._stop_deadline:
                self._finish_stop(now)
            return None
        self._raise(FAULT_ENCODER_TIMEOUT, now)
        self._checker.forget()
        self._rate.reset()
        return self._zero(None, now)

    # --- faults, reset, quick stop -------------------------------------------------------
    def _raise(self, bits: int, now: float) -> None:
        self._faults |= bits
        self._state = DriveState.FAULT
        self._following.stop()
        self._stall.reset()
        self._edges.report(self._faults, self._log.logger, consequence=": 0 A until reset_fault")

    def persisting(self, now: float) -> int:
        """Fault causes present at ``now`` [s] (a reset is refused while any is)."""
        bits = FAULT_NONE
        received = self._checker.received
        if received is None or now - received > self._sup.encoder_timeout or self._sources < 1:
            bits |= FAULT_ENCODER_TIMEOUT  # no publisher left: no sample can come
        if self._sources > 1:
            bits |= FAULT_MULTIPLE_SOURCES
        return bits | (self._last_bits & (FAULT_ENCODER_NONFINITE | FAULT_ENCODER_STAMP))

    def reset_fault(self, now: float) -> tuple[bool, str]:
        """Leave FAULT or DISABLED; the axis then holds where it is (its next sample).

        Returns (accepted, reason). Refused while a cause persists (no encoder sample within
        encoder_timeout or no encoder source at all, more than one encoder source, the last sample non-finite or stamped
        out of order), or when there is nothing to reset.
        """
        if self._state is DriveState.NOT_READY:
            return False, f"refused: the cause persists ({describe_faults(FAULT_NO_ENCODER)})"
        if self._state not in (DriveState.FAULT, DriveState.DISABLED):
            return False, f"nothing to reset: state {self._state.name}"
        causes = self.persisting(now)
        if causes:
            reason = f"refused: the cause persists ({describe_faults(causes)})"
            self._log.say("reset", "warning", f"reset_fault {reason}", now)
            return False, reason
        cleared = describe_faults(self._faults)
        self._faults = FAULT_NONE
        self._edges.report(FAULT_NONE, self._log.logger)
        self._checker.forget()  # the next sample is the new reference
        self._rate.reset()
        self._state = DriveState.ENABLED
        self._rearm = True
        self._stop_deadline = math.inf
        self._log.say("reset", "info", f"reset_fault accepted ({cleared}): holding at the next sample", now)
        return True, f"reset ({cleared}); holding the position of the next sample"

    def quick_stop(self, now: float) -> float:
        """Brake to rest under control, then 0 A (DISABLED); returns its bound [s].

        ENABLED and moving: the target becomes the stopping point y + v_hat |v_hat| /
        (2 b alpha u_max) (clamped to the soft limits), the PTOS law brakes to it, and the
        stop ends when |v_hat| < standstill_speed with |e| <= y_l for REST_SAMPLES
        samples, or at ``quick_stop_time``. At rest already (|v_hat| < standstill_speed) or in
        any other state there is nothing to brake: 0 A at once (a FAULT stays a FAULT).
        """
        if self._state is DriveState.QUICK_STOP:
            return max(0.0, self._stop_deadline - now)
        at_rest = abs(self._v_hat) < self._sup.standstill_speed
        if (self._state is not DriveState.ENABLED or self._sample is None or self._target is None
                or at_rest):  # nothing to brake: 0 A at once
            if self._state is not DriveState.FAULT:
                self._finish_stop(now)
            return 0.0
        v = self._v_hat
        self._target = clamp_to_limits(stopping_point(self._sample[0], v, self._params), self._sup)
        self._state = DriveState.QUICK_STOP
        self._stop_deadline = now + self._sup.quick_stop_time
        self._at_rest = 0
        self._log.logger.info(f"quick stop: braking from {v:.3g} rad/s to {self._target:.6g} rad")
        return self._sup.quick_stop_time

    def disable(self, now: float) -> None:
        """Servo off at once, without braking (the lifecycle's inactive state: the gate
        already commands 0 A): DISABLED; a FAULT stays a FAULT. Leave it with
        :meth:`reset_fault` (the axis then holds where it is)."""
        if self._state is not DriveState.FAULT:
            self._state = DriveState.DISABLED
            self._stop_deadline = math.inf

    def stop_done(self) -> bool:
        """True when a quick stop is over (the axis is at 0 A: DISABLED or FAULT)."""
        return self._state in (DriveState.DISABLED, DriveState.FAULT)

    def _stop_finished(self, now: float) -> bool:
        if self._at_rest >= REST_SAMPLES or now >= self._stop_deadline:
            self._finish_stop(now)
            return True
        return False

    def _finish_stop(self, now: float) -> None:
        if self._state is DriveState.QUICK_STOP:
            how = "at rest" if self._at_rest >= REST_SAMPLES else "quick_stop_time reached"
            self._log.logger.info(f"quick stop done ({how}): 0 A")
        self._state = DriveState.DISABLED

    # --- outputs -----------------------------------------------------------------------
    def _restart(self, y: float) -> None:
        """Start at rest at y [rad] (first sample)."""
        self._controller.reset(y)
        self._following.reset(y)
        self._stall.reset()
        self._u_held = 0.0
        self._fed = 0

    def _resume(self, y: float) -> None:
        """Resume at y [rad] after a reset: with the observer's estimates when it has been
        fed with valid samples long enough to have converged (FED_SAMPLES, about 4/omega_o
        at the paper's values), else from rest."""
        if self._fed < FED_SAMPLES:
            self._restart(y)
            return
        self._following.reset(y, self._v_hat)
        self._stall.reset()

    def _setpoint(self) -> float:
        return _NAN if self._target is None else self._target

    def _zero(self, y: float | None, now: float) -> LoopOutput:
        """0 A with the observer fed (y None or non-finite: its own prediction)."""
        valid = y is not None and self._sample is not None and self._sample[2] == FAULT_NONE
        y_obs = y if valid else None  # an untrusted sample does not feed the observer
        self._fed = self._fed + 1 if valid else 0
        out = self._controller.step_fault(y_obs, self._target)
        self._u_held, self._v_hat = 0.0, out.v_hat
        mode = MODE_FAULT if self._state is DriveState.FAULT else MODE_DISABLED
        position = _NAN if y is None else y
        if y is None and self._sample is not None:
            position = self._sample[0]
        return self._output(out, mode, position, True)

    def _idle(self, y: float) -> LoopOutput:
        self._controller.reset(y)
        self._following.reset(y)
        self._u_held = 0.0
        return LoopOutput(0.0, 0.0, 0.0, 0.0, 0.0, MODE_IDLE, FAULT_NONE, _NAN, y, True)

    def _output(self, out: ControlOutput, mode: int, y: float, command: bool) -> LoopOutput:
        # tuple.__new__ skips the NamedTuple's Python-level __new__ (a few us per sample)
        return _new(LoopOutput, (out.u_applied, out.u_unsaturated, out.e, out.v_hat, out.d_hat,
                                 mode, self._faults, self._setpoint(), y, command))

    def last_words(self, position: float) -> LoopOutput:
        """The final output at shutdown: 0 A (mode DISABLED, estimates as they were)."""
        return LoopOutput(0.0, 0.0, _NAN if self._target is None else self._target - position,
                          self._v_hat, 0.0, MODE_DISABLED, self._faults, self._setpoint(),
                          position, True)
