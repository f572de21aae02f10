"""Following-error and stall monitors of the drive (pure; SI units).

Following error. A nominal model of the axis runs beside the observer: the double
integrator (1) with the controller's b, driven by what the controller believes acts on the
axis, the applied current plus the disturbance estimate, u + d_hat [A]:

    y_m(k+1) = y_m + T v_m + b T^2 / 2 (u_k + d_hat_k) + T l1 (y_k - y_m)
    v_m(k+1) = v_m + b T (u_k + d_hat_k)             + T l2 (y_k - y_m)

with the weak correction l1 = 2 omega_f, l2 = omega_f^2 (a critically damped error
dynamics of bandwidth omega_f << omega_o): slow model errors (b off by 25 %, the observer's
lag behind a load) are followed, a sudden departure of the measured position -- an offset
appearing, a second source, a coupling that slips -- is not. A FAULT when
|y_k - y_m(k)| > following_error_window.

Stall. While |u| = u_max the axis must move: when the encoder stays within
``stall_motion`` of where it was at the start of (or the last motion during) saturation
for ``stall_time``, the axis is stalled (blocked, or the encoder frozen).
"""

from __future__ import annotations


class FollowingErrorMonitor:
    """|y - y_m| of the nominal model above (b [rad/(s^2 A)], T [s], omega_f [rad/s])."""

    def __init__(self, b: float, T: float, omega_f: float) -> None:
        self.configure(b, T, omega_f)
        self._y_m: float | None = None
        self._v_m = 0.0

    def configure(self, b: float, T: float, omega_f: float) -> None:
        """New model constants; the model state is kept."""
        self._T = T
        self._bT = b * T
        self._bT2 = 0.5 * b * T * T
        self._g1 = 2.0 * omega_f * T
        self._g2 = omega_f * omega_f * T

    def reset(self, y: float, v: float = 0.0) -> None:
        """Start the model at position y [rad], speed v [rad/s]."""
        self._y_m, self._v_m = float(y), float(v)

    def stop(self) -> None:
        """No model until the next :meth:`reset` (:meth:`error` returns 0)."""
        self._y_m = None

    def error(self, y: float) -> float:
        """y - y_m [rad] of this sample (0 before :meth:`reset`)."""
        return 0.0 if self._y_m is None else y - self._y_m

    def advance(self, y: float, u: float, d_hat: float) -> None:
        """Correct with sample y [rad], then predict the next sample with u + d_hat [A]."""
        y_m = self._y_m
        if y_m is None:
            return
        e = y - y_m
        a = u + d_hat
        v_m = self._v_m
        self._y_m = y_m + self._T * v_m + self._bT2 * a + self._g1 * e
        self._v_m = v_m + self._bT * a + self._g2 * e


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
