"""Following-error, stall and sample-rate monitors of the drive (pure; SI units).

Following error. A nominal model of the axis runs beside the observer: the double
integrator (1) with the controller's b, driven by what the controller believes acts on the
axis, the applied current plus the disturbance estimate, u + d_hat [A]:

    y_m(k+1) = y_m + dt v_m + b dt^2 / 2 (u_k + d_hat_k) + dt l1 (y_k - y_m)
    v_m(k+1) = v_m + b dt (u_k + d_hat_k)              + dt l2 (y_k - y_m)

(dt the interval between the samples' stamps, T nominally)
with the weak correction l1 = 2 omega_f, l2 = omega_f^2 (a critically damped error
dynamics of bandwidth omega_f << omega_o): slow model errors (b off by 25 %, the observer's
lag behind a load) are followed, a sudden departure of the measured position -- an offset
appearing, a second source, a coupling that slips -- is not. A FAULT when
|y_k - y_m(k)| > following_error_window.

Stall. While |u| = u_max the axis must move: when the encoder stays within
``stall_motion`` of where it was at the start of (or the last motion during) saturation
for ``stall_time``, the axis is stalled (blocked, or the encoder frozen).

Sample rate. The law, the observer and the nominal model are designed for samples every T:
an encoder sampled at another rate (a drive configured for 5 kHz, a SYNC at 250 Hz) is a
plant the design does not hold for. The median of the last ``sample_rate_window`` intervals
between the samples' stamps is the measured period T_m; once the window is full,
|T_m - T| > sample_rate_tolerance T is the fault, the measured rate 1/T_m named. A median:
jitter, a late sample and the early one after it, a few dropped samples leave it at T; a
persistent rate moves it within half a window.
"""

from __future__ import annotations

from collections import deque


class FollowingErrorMonitor:
    """|y - y_m| of the nominal model above (b [rad/(s^2 A)], omega_f [rad/s]).

    The model is propagated over the actual interval between the samples' stamps, dt [s]
    (a realtime plant is sampled when its timer fires, not exactly every T).
    """

    def __init__(self, b: float, omega_f: float) -> None:
        self.configure(b, omega_f)
        self._y_m: float | None = None
        self._v_m = 0.0
        self._a = 0.0  # b (u + d_hat) held since the last sample [rad/s^2]
        self._a_d = 0.0  # its disturbance part b d_hat [rad/s^2]
        self._e = 0.0

    def configure(self, b: float, omega_f: float) -> None:
        """New model constants; the model state is kept."""
        self._b = b
        self._l1 = 2.0 * omega_f
        self._l2 = omega_f * omega_f

    def reset(self, y: float, v: float = 0.0) -> None:
        """Start the model at position y [rad], speed v [rad/s], at rest input."""
        self._y_m, self._v_m, self._a, self._e = float(y), float(v), 0.0, 0.0
        self._a_d = 0.0

    def stop(self) -> None:
        """No model until the next :meth:`reset` (:meth:`error` returns 0)."""
        self._y_m = None

    def error(self, y: float, dt: float, motion: tuple[float, float] | None = None) -> float:
        """Predict the model dt [s] ahead and return y - y_m [rad] of this sample (0 before
        :meth:`reset`); :meth:`advance` then corrects with it. ``motion``: the motion
        (Y [rad], V [rad/s]) of the commands as they acted over dt (measured sample timing,
        :func:`~ptos_servo.core.observer.input_motion`) instead of the last u held."""
        y_m = self._y_m
        if y_m is None:
            return 0.0
        a, v_m = self._a, self._v_m
        if motion is None:
            y_m += (v_m + 0.5 * a * dt) * dt
            v_m += a * dt
        else:
            a_d = self._a_d
            y_m += (v_m + 0.5 * a_d * dt) * dt + motion[0]
            v_m += a_d * dt + motion[1]
        e = y - y_m
        # the correction of this interval (explicit, omega_f dt << 1)
        self._y_m, self._v_m, self._e = y_m + self._l1 * dt * e, v_m + self._l2 * dt * e, e
        return e

    @property
    def last_error(self) -> float:
        """y - y_m of the last :meth:`error` [rad]."""
        return self._e

    def advance(self, u: float, d_hat: float) -> None:
        """The input held until the next sample: u + d_hat [A]."""
        self._a = self._b * (u + d_hat)
        self._a_d = self._b * d_hat


class StallMonitor:
    """Saturated current without motion (u_max [A], stall_time [s], stall_motion [rad])."""

    def __init__(self, u_max: float, stall_time: float, stall_motion: float) -> None:
        self.configure(u_max, stall_time, stall_motion)
        self._anchor: tuple[float, float] | None = None  # (y, t) of the last motion

    def configure(self, u_max: float, stall_time: float, stall_motion: float) -> None:
        """New limits; an ongoing observation is kept."""
        self._u_sat = u_max * (1.0 - 1e-9)
        self._time = stall_time
        self._motion = stall_motion

    def reset(self) -> None:
        """Forget the ongoing observation."""
        self._anchor = None

    def stalled(self, y: float, u_held: float, now: float) -> bool:
        """True when, with u_held [A] applied since the last sample, the axis at y [rad]
        has not moved by stall_motion for stall_time up to ``now`` [s]."""
        if -self._u_sat < u_held < self._u_sat:
            self._anchor = None
            return False
        anchor = self._anchor
        if anchor is None or abs(y - anchor[0]) > self._motion:
            self._anchor = (y, now)
            return False
        return now - anchor[1] >= self._time


class SampleRateMonitor:
    """The encoder's sample period against T (period T [s], tolerance [fraction of T],
    window [intervals]); see the module docstring.

    The median of the window is off the band [T (1 - tolerance), T (1 + tolerance)] exactly
    when more than half of its intervals are off on one side: the monitor counts them (O(1)
    a sample) and sorts the window only to name the rate once it is off.
    """

    def __init__(self, period: float, tolerance: float, window: int) -> None:
        self._intervals: deque[float] = deque()
        self._window = 0
        self._low = self._high = 0  # intervals of the window below / above the band
        self.configure(period, tolerance, window)

    def configure(self, period: float, tolerance: float, window: int) -> None:
        """New limits; the observation starts afresh."""
        self._period = float(period)
        self._tolerance = float(tolerance)
        self._band = (period * (1.0 - tolerance), period * (1.0 + tolerance))
        self._window = int(window)
        self.reset()

    def reset(self) -> None:
        """Forget the intervals (a new reference: after a fault, a timeout, a restart)."""
        self._intervals.clear()
        self._low = self._high = 0

    def _side(self, dt: float) -> int:
        low, high = self._band
        return -1 if dt < low else (1 if dt > high else 0)

    def median(self) -> float:
        """The median interval of the window [s] (NaN when empty)."""
        ordered = sorted(self._intervals)
        n = len(ordered)
        if n == 0:
            return float("nan")
        half = n // 2
        return ordered[half] if n % 2 else 0.5 * (ordered[half - 1] + ordered[half])

    def off_rate(self, dt: float) -> float | None:
        """Take the interval dt [s] since the previous valid sample; the measured rate
        1/median [Hz] when the full window's median is off T by more than the tolerance,
        else None."""
        intervals = self._intervals
        intervals.append(dt)
        side = self._side(dt)
        if side < 0:
            self._low += 1
        elif side > 0:
            self._high += 1
        if len(intervals) > self._window:
            gone = self._side(intervals.popleft())
            if gone < 0:
                self._low -= 1
            elif gone > 0:
                self._high -= 1
        elif len(intervals) < self._window:
            return None
        if 2 * self._low <= self._window and 2 * self._high <= self._window:
            return None
        return 1.0 / self.median()

    @property
    def period(self) -> float:
        """The nominal period T [s]."""
        return self._period

    @property
    def tolerance(self) -> float:
        """The tolerance [fraction of T]."""
        return self._tolerance

    @property
    def window(self) -> int:
        """The intervals of the window."""
        return self._window
