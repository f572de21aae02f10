"""Extended state observer for velocity v and lumped disturbance d, (9)-(10), (23).

The plant (1)-(2) with the disturbance as an extra state (d' = 0), measured position y only.
The reduced-order observer estimates w = [v, d]. Both variants run at the controller's
sample period T and reduce to the same recursion, evaluated with plain floats::

    w_hat[k] = F w_hat[k-1] + G u[k-1] + H (y[k] - y[k-1])

where u[k-1] is the (saturated) control held over [t_{k-1}, t_k). The estimate at t_k uses
the measurement y[k] of the same instant (a "current" observer, no extra delay).

``"zoh"`` -- designed on the exact zero-order-hold model of the sampled plant::

    y+ = y + T v + b T^2/2 (u + d),   v+ = v + b T (u + d),   d+ = d

i.e. with x = [y; w]: y+ = y + A12 w + B1 u, w+ = A22 w + B2 u, A12 = [T, bT^2/2],
A22 = [[1, bT], [0, 1]], B1 = bT^2/2, B2 = [bT, 0]. The observer
w_hat+ = A22 w_hat + B2 u + L (y+ - y - A12 w_hat - B1 u) has error dynamics
(A22 - L A12); L places its two poles at z = exp(s T) for the continuous Butterworth pair
s = omega_o (-1 +- j) / sqrt(2) of (23). So F = A22 - L A12, G = B2 - L B1, H = L.
Under a known input and constant d it is exact after its transient (no bias).

Input delay (``input_delay`` tau, 0 <= tau <= MAX_DELAY_PERIODS T = 2 T, default 0): the
command u[k] acts from t_k + tau. Split tau = m T + f into m whole periods and a fraction
0 <= f < T (:func:`~ptos_servo.core.sampled.delay_split`; a synchronous fieldbus command acting at the next SYNC is
m = 1, f = 0). Over [t_k, t_k+1) the command u[k-m-1] acts for f, then u[k-m] for h = T - f.
Exactly (x = [y, v, d])::

    x[k+1] = A x[k] + B0 u[k-m] + B1 u[k-m-1]
    B0 = [b h^2/2, b h, 0],   B1 = [b f (T - f/2), b f, 0]    (B0 + B1 = [bT^2/2, bT, 0])

(:func:`~ptos_servo.core.sampled.delayed_zoh_model`): the undelayed model's A, hence F = A22 - L A12 and the poles,
unchanged; G0 = B0_w - L B0_y, G1 = B1_w - L B1_y, and the recursion becomes

    w_hat[k] = F w_hat[k-1] + G0 u[k-1-m] + G1 u[k-2-m] + H (y[k] - y[k-1])

the observer keeping the m + 1 commands before the last (:attr:`ExtendedStateObserver.in_flight`).
Under a known input and constant d its error obeys e+ = F e whatever m and f: after its
transient it is exact on the delayed plant. tau = 0 gives B1 = 0, G1 = 0: the plain ZOH
observer to the bit. Without the model, on a plant whose command acts tau < T late, a ramp of
the command (u[k] - u[k-1] = c T) biases d_hat by -c tau.

The commands in flight. At t_k the m commands u[k-m], ..., u[k-1] (and the end of u[k-1-m])
have still to act before the command computed now does: over [t_k, t_k + m T) u[k-1-m] acts
for f, u[k-m+i] from f + i T for T (i = 0 .. m-2), u[k-1] from f + (m-1) T for T - f. Their
motion on y'' = b u from rest is linear in them, Y = sum_j c_y[j] u[k-1-j],
V = sum_j c_v[j] u[k-1-j] (j = 0 .. m; :func:`~ptos_servo.core.sampled.flight_gains`), so
the state at t_k + m T is predicted exactly by

    y_p = y + m T v_hat + b (m T)^2/2 d_hat + Y,   v_p = v_hat + b m T d_hat + V

and from there the new command acts after the fraction f, the previous one u[k-1] acting
first: the undelayed (f = 0) or split-sample (f > 0) model of the law, shifted by m T
(the controller's predictor, :mod:`ptos_servo.core.controller`).

Current lag (``tau_i`` > 0, ZOH variant without input delay; the controller's current-lag
model, :mod:`ptos_servo.core.controller`): the current i follows the command as
i' = (u - i)/tau_i, so over a sample with u held and q = i - u at its start the plant
moves by the known extra E q beyond the ZOH model, E_v = b tau_i (1 - a),
E_y = b tau_i (T - tau_i (1 - a)), a = e^{-T/tau_i} (:func:`current_lag`). The recursion
gains the known-input term G_q q[k-1], G_q = [E_v - L_v E_y, -L_d E_y] with the observer's
own gain L (= H); F and the poles are unchanged (the lag state is known, not estimated).

Measured sample timing (``sample_timing = "measured"``, ZOH variant; :class:`SampleTiming`,
:meth:`ExtendedStateObserver.update_measured`): a realtime drive samples at jittered instants
and applies each command when it arrives, so over an interval the command changes at times
the controller knows only afterwards (its own publications). An update then uses the
interval dt since the last sample (from the stamps) and the command as it acted, piecewise
constant: (offset s_j, u_j), the first at s = 0. The known input moves the plant by
V = b sum u_j h_j and Y = sum (V_j h_j + b u_j h_j^2/2) (V_j the part of V before segment j,
h_j its length; with a current lag the segments' exact lag responses,
:func:`input_motion`), and the observer predicts y + dt v + b dt^2/2 d + Y, v + b dt d + V,
d, corrected by the gain L(dt) of the same poles s (z = exp(s dt), :func:`sampled_gain`).
For dt = T and the commands at their nominal instants this is the recursion above; the
controller then takes the precomputed matrices (lockstep: bit for bit the nominal observer).
A controller that stalled and answers a backlog of samples late is modelled as it acted:
the old command for the whole stall, the late answers at their arrival.

``"paper"`` -- the paper's continuous reduced-order observer (10) with the gain of (23),
L = -[sqrt(2) omega_o, omega_o^2 / b]:  x_v' = M x_v + B2c sat(u) - M L y,  w_hat = x_v - L y,
M = A22c + L A12c = [[-sqrt(2) omega_o, b], [-omega_o^2/b, 0]], B2c = [b, 0]. Discretised
exactly (matrix exponential) with y and sat(u) held constant over each sample at their
values at t_{k-1} (MATLAB's c2d 'zoh' of the observer); then F = e^{MT},
G = int_0^T e^{Ms} ds B2c, H = -L. Holding y constant while the true y moves delays it by
about T/2, which leaves a bias: to first order in T, at constant speed v,
v_hat - v = (sqrt(2) omega_o T / 2) v (15.6 % at the paper's values) and
d_hat - d = (omega_o^2 T / (2 b)) v; the settling of Table 2 is about 50 % slower with it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from ptos_servo.core.params import PtosParams
from ptos_servo.core.sampled import DESIGNS, delay_split, flight_gains, observer_arrays, sampled_gain

def delayed_observer_matrices(params: PtosParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(F, G0, G1, H) of w_hat[k] = F w_hat[k-1] + G0 u[k-1-m] + G1 u[k-2-m] + H (y[k] - y[k-1])
    for ``params`` (b, T, omega_o, observer variant, input_delay = m T + f), as arrays; G1 = 0
    when f = 0."""
    return observer_arrays(params.observer, params.b, params.T, params.omega_o, params.input_delay)


class SampleTiming(NamedTuple):
    """The measured timing of one observer update (``sample_timing = "measured"``)."""

    dt: float  # interval from the last sample to this one [s], > 0
    #: the command as it acted over the interval: (offset [s] in [0, dt), u [A]) from which
    #: each acted, in time order, the first at offset 0
    commands: tuple[tuple[float, float], ...]
    #: the expected delay of the command answering this sample [s] (the controller's law
    #: acts on the state predicted to then; 0: at the sample)
    lead: float = 0.0


#: Intervals within this of T (with tau = input_delay) use the nominal matrices [s].
TIMING_TOLERANCE = 1e-9


def input_motion(b: float, timing: SampleTiming, tau_i: float = 0.0,
                 i0: float = 0.0) -> tuple[float, float, float]:
    """(Y [rad], V [rad/s], i_end [A]): the motion the piecewise-constant command of
    ``timing`` adds over its interval on y'' = b i (zero initial speed), and the current at
    its end. Without a lag (tau_i = 0) i = u; with one, i' = (u - i)/tau_i from i0 [A]:
    over a segment of length h with q = i - u at its start, the speed gains
    b (u h + q tau_i (1 - a)) and the position b (u h^2/2 + q tau_i (h - tau_i (1 - a))),
    a = e^{-h/tau_i} (the :class:`CurrentLag` terms at h)."""
    commands, dt = timing.commands, timing.dt
    y_acc = v_acc = 0.0
    i = i0
    last = len(commands) - 1
    for j, (start, u) in enumerate(commands):
        h = (commands[j + 1][0] if j < last else dt) - start
        if h <= 0.0:
            continue
        if tau_i > 0.0:
            lag = current_lag(b, h, tau_i)
            q = i - u
            dv = b * u * h + lag.e_v * q
            dy = 0.5 * b * u * h * h + lag.e_y * q
            i = u + lag.a * q
        else:
            dv, dy, i = b * u * h, 0.5 * b * u * h * h, u
        y_acc += v_acc * h + dy
        v_acc += dv
    return y_acc, v_acc, i


class CurrentLag(NamedTuple):
    """One sample of the first-order current lag i' = (u - i)/tau_i with u held and
    q = i - u [A] at its start: i = u + a q at its end, and the motion beyond the ZOH
    model's is [E_y, E_v] q (all 0 for tau_i = 0)."""

    a: float  # e^{-T/tau_i}
    e_v: float  # b tau_i (1 - a) [rad/s per A]
    e_y: float  # b tau_i (T - tau_i (1 - a)) [rad per A]


def current_lag(b: float, T: float, tau_i: float) -> CurrentLag:
    """:class:`CurrentLag` for plant gain b [rad/(s^2 A)], period T [s] and current-loop time
    constant tau_i >= 0 [s] (exact for the lag; zeros for tau_i = 0)."""
    if tau_i <= 0.0:
        return CurrentLag(0.0, 0.0, 0.0)
    a = math.exp(-T / tau_i)
    return CurrentLag(a, b * tau_i * (1.0 - a), b * tau_i * (T - tau_i * (1.0 - a)))


class ExtendedStateObserver:
    """Discrete reduced-order ESO: position samples in, (v_hat [rad/s], d_hat [A]) out.

    With an input delay tau = m T + f > 0 the recursion uses the commands u[k-1-m] and
    u[k-2-m] (module docstring); the observer keeps the commands still in flight itself
    (:attr:`in_flight`). With a current lag (tau_i > 0) it also takes the lag's known input
    q = i_hat - u of the last sample (:meth:`update`; the modelled current i_hat is the
    controller's).
    """

    __slots__ = ("_f", "_g", "_g1", "_h", "_b", "_T", "_b1y", "v_hat", "d_hat", "_y_prev",
                 "_u_older", "variant", "input_delay", "_lagged", "_lag_e_y", "_lag_g",
                 "_omega_o", "_whole", "_flight", "_fraction", "_flight_gains", "_tau_i")

    def __init__(self, params: PtosParams, y0: float = 0.0) -> None:
        self.v_hat = 0.0
        self.d_hat = 0.0
        self._y_prev = float(y0)
        self._u_older = 0.0
        self._whole = 0
        self._flight: tuple[float, ...] = (0.0,)
        self.configure(params)

    def configure(self, params: PtosParams) -> None:
        """Adopt the design of ``params`` (b, T, omega_o, observer, input_delay, tau_i) keeping
        the estimates and the command history (a longer delay takes the commands before the
        kept ones as the oldest kept)."""
        self.variant = params.observer
        self.input_delay = params.input_delay
        self._f, self._g, self._g1, self._h = DESIGNS[params.observer](
            params.b, params.T, params.omega_o, params.input_delay)
        self._b = params.b
        self._T = params.T
        self._omega_o = params.omega_o
        kept = self.in_flight
        self._whole, tau = delay_split(params.T, params.input_delay)
        self._flight = (kept + (kept[-1],) * self._whole)[:self._whole + 1]
        self._fraction = tau
        self._flight_gains = flight_gains(params.b, params.T, params.input_delay)
        self._tau_i = params.tau_i
        self._b1y = params.b * tau * (params.T - tau / 2.0)  # B1_y of DelayedModel
        lag = current_lag(params.b, params.T, params.tau_i)
        self._lagged = params.tau_i > 0.0
        self._lag_e_y = lag.e_y
        self._lag_g = ((lag.e_v - self._h[0] * lag.e_y, -self._h[1] * lag.e_y) if self._lagged
                       else (0.0, 0.0))

    @property
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F, G0, H) of the recursion as arrays (for analysis and tests; G1: :attr:`g1`)."""
        f00, f01, f10, f11 = self._f
        return np.array([[f00, f01], [f10, f11]]), np.array(self._g), np.array(self._h)

    @property
    def g1(self) -> np.ndarray:
        """G1, the gain of u[k-2-m] (zero without a fractional input delay)."""
        return np.array(self._g1)

    @property
    def lag_gain(self) -> np.ndarray:
        """G_q, the gain of the current lag's known input q (zero without a lag)."""
        return np.array(self._lag_g)

    def reset(self, y: float, v_hat: float = 0.0, d_hat: float = 0.0) -> None:
        """Start from position y [rad] with the given estimates (default: at rest, d = 0) and
        no command before (u = 0)."""
        self._y_prev = float(y)
        self.v_hat = float(v_hat)
        self.d_hat = float(d_hat)
        self._u_older = 0.0
        self._flight = (0.0,) * (self._whole + 1)

    @property
    def command_before(self) -> float:
        """The command of the last update [A]: with an input delay, the one still acting for
        tau after the next sample."""
        return self._u_older

    @property
    def in_flight(self) -> tuple[float, ...]:
        """The commands of the last m + 1 updates [A], the newest first: (u[k-1], ...,
        u[k-1-m]) after the update of sample k; those the plant has still to feel (all of
        u[k-m] ... u[k-1], the end of u[k-1-m]) with a delay of m whole periods and more."""
        return self._flight if self._whole else (self._u_older,)

    @property
    def position(self) -> float:
        """The last position the observer was fed (or predicted) [rad]."""
        return self._y_prev

    def acting(self, u_applied: float) -> tuple[float, float]:
        """(u[k-1-m], u[k-2-m]) for u_applied = u[k-1]: the commands acting over the last
        sample, for h = T - f and first for f; (u_applied, the one before) for m = 0."""
        if not self._whole:
            return u_applied, self._u_older
        m = self._whole
        flight = self._flight
        return (flight[m - 1], flight[m])

    def acting_timing(self, u_applied: float) -> SampleTiming:
        """The commands acting over the next interval, T long, under the nominal timing, for
        u_applied = u[k-1]: u[k-2-m] for the fraction f, then u[k-1-m]."""
        u_new, u_old = self.acting(u_applied)
        if self._fraction > 0.0:
            return SampleTiming(self._T, ((0.0, u_old), (self._fraction, u_new)))
        return SampleTiming(self._T, ((0.0, u_new),))

    def flight_motion(self, i0: float = 0.0) -> tuple[float, float, float]:
        """(Y [rad], V [rad/s], i [A]): the motion the commands in flight (:attr:`in_flight`)
        add on y'' = b i over the next m T from rest, and the modelled current at its end
        (module docstring; zeros for m = 0). Without a current lag Y, V are
        :func:`~ptos_servo.core.sampled.flight_gains` on the commands; with one (tau_i > 0,
        whole periods only) :func:`input_motion` of u[k-m+i] over [i T, (i+1) T) from the
        current i0 [A]."""
        m = self._whole
        flight = self._flight
        if not m:
            return 0.0, 0.0, i0
        if self._lagged:
            timing = SampleTiming(m * self._T, tuple((i * self._T, flight[m - 1 - i]) for i in range(m)))
            return input_motion(self._b, timing, self._tau_i, i0)
        motion_y = motion_v = 0.0
        for c_y, c_v, u in zip(*self._flight_gains, flight):
            motion_y += c_y * u
            motion_v += c_v * u
        return motion_y, motion_v, flight[0]

    def predicted_position(self, u_applied: float) -> float:
        """One-sample prediction of y by the ZOH model from the estimates and the commands
        acting (u_new = u[k-1-m] for T - f, u_old = u[k-2-m] for f first: B0_y u_new +
        B1_y u_old, B0_y + B1_y = bT^2/2)."""
        T = self._T
        u_new, older = self.acting(u_applied)
        return (self._y_prev + T * self.v_hat + 0.5 * self._b * T * T * (u_new + self.d_hat)
                + self._b1y * (older - u_new))

    def update(self, y: float | None, u_applied: float, lag_q: float = 0.0) -> tuple[float, float]:
        """Advance one sample: y = y[k] [rad] (None: lost, use the model's prediction) and
        u_applied = the saturated control u[k-1] computed at the last sample [A] (with an input
        delay of m whole periods the observer uses the commands it keeps in flight); returns
        (v_hat, d_hat). With a current lag, lag_q = i_hat[k-1] - u[k-1] [A], the modelled
        current's distance from that control at the sample's start (ignored without a lag).
        """
        lagged = self._lagged
        if y is None:
            y = self.predicted_position(u_applied)
            if lagged:
                y += self._lag_e_y * lag_q
        f00, f01, f10, f11 = self._f
        dy = y - self._y_prev
        v, d = self.v_hat, self.d_hat
        u_new, older = self.acting(u_applied)
        g1 = self._g1
        self.v_hat = f00 * v + f01 * d + self._g[0] * u_new + self._h[0] * dy + g1[0] * older
        self.d_hat = f10 * v + f11 * d + self._g[1] * u_new + self._h[1] * dy + g1[1] * older
        if lagged:
            self.v_hat += self._lag_g[0] * lag_q
            self.d_hat += self._lag_g[1] * lag_q
        self._y_prev = y
        self._u_older = u_applied
        if self._whole:
            self._flight = (u_applied, *self._flight[:-1])
        return self.v_hat, self.d_hat

    def update_measured(self, y: float, dt: float, motion_y: float, motion_v: float,
                        u_applied: float) -> tuple[float, float]:
        """Advance over a measured interval dt [s] (ZOH variant): y = y[k] [rad], the known
        input's motion (motion_y [rad], motion_v [rad/s], :func:`input_motion`) and the last
        command u_applied [A] (kept as the command before the next); returns (v_hat, d_hat)."""
        b = self._b
        v, d = self.v_hat, self.d_hat
        y_pred = self._y_prev + dt * v + 0.5 * b * dt * dt * d + motion_y
        l_v, l_d = sampled_gain(b, dt, self._omega_o)
        innovation = y - y_pred
        self.v_hat = v + b * dt * d + motion_v + l_v * innovation
        self.d_hat = d + l_d * innovation
        self._y_prev = y
        self._u_older = u_applied
        return self.v_hat, self.d_hat
