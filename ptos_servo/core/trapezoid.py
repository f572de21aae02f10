"""Trapezoidal motion profile (bounded acceleration and speed), as drives plan point-to-point moves.

A move from position x0 [rad] with speed v0 [rad/s] to the target x1 [rad], at rest there, with
|acceleration| = a_max [rad/s^2] and |speed| <= v_max [rad/s] (math.inf: no speed limit, a
triangle). Three phases: accelerate (duration t_a) at s*a_max towards the cruise speed v_r,
cruise at v_r (t_v), decelerate at -s*a_max (t_d) to rest at x1; s = +-1 the direction. This
is the planner of ODrive's ``TrapezoidalTrajectory`` (with equal acceleration and
deceleration), also what ros2_control's joint trajectory tools produce for one segment.

From rest (v0 = 0), with theta = |x1 - x0|, the closed forms the tests check:

* trapezoid (theta >= v_max^2 / a_max): duration theta / v_max + v_max / a_max;
* triangle (otherwise): duration 2 sqrt(theta / a_max), peak speed sqrt(a_max theta).

A start at speed v0 (a new target mid-move) first brakes if the axis would otherwise pass the
target or exceed v_max (the direction s is that of x1 minus the stopping point x0 + v0|v0|/(2 a)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ptos_servo.validation import check_range


@dataclass(frozen=True)
class ProfileSample:
    """Reference at one instant: position [rad], speed [rad/s], acceleration [rad/s^2]."""

    position: float
    speed: float
    acceleration: float


@dataclass(frozen=True)
class TrapezoidProfile:
    """A planned move (see the module docstring); build it with :meth:`plan`.

    Attributes: x0, v0 the start state [rad, rad/s]; x1 the target [rad]; v_r the cruise (or
    peak) speed [rad/s]; a_acc, a_dec the signed accelerations of the first and last phase
    [rad/s^2]; t_a, t_v, t_d the phase durations [s].
    """

    x0: float
    v0: float
    x1: float
    v_r: float
    a_acc: float
    a_dec: float
    t_a: float
    t_v: float
    t_d: float

    @classmethod
    def plan(cls, x0: float, x1: float, a_max: float, v_max: float = math.inf, v0: float = 0.0) -> "TrapezoidProfile":
        """Plan the time-shortest move x0 -> x1 under |a| <= a_max, |v| <= v_max, from speed v0."""
        check_range("a_max", a_max, 0.0, low_open=True)
        check_range("v_max", v_max, 0.0, low_open=True, allow_inf=True)
        for name, value in (("x0", x0), ("x1", x1), ("v0", v0)):
            check_range(name, value)
        dx = x1 - x0
        stop = v0 * abs(v0) / (2.0 * a_max)  # signed distance to come to rest from v0
        s = 1.0 if dx - stop >= 0.0 else -1.0
        if dx == 0.0 and v0 == 0.0:
            return cls(x0, 0.0, x1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        a_acc = s * a_max if s * v0 <= v_max else -s * a_max  # above v_max: brake to it first
        a_dec = -s * a_max
        v_r = s * v_max
        t_a = (v_r - v0) / a_acc if math.isfinite(v_max) else math.inf
        t_d = v_max / a_max
        dx_min = 0.5 * t_a * (v_r + v0) + 0.5 * t_d * v_r if math.isfinite(v_max) else math.inf
        if s * dx < s * dx_min or not math.isfinite(v_max):
            # no cruise: peak speed where the accelerating and braking parabolas meet
            v_r = s * math.sqrt(max(0.5 * v0 * v0 + a_max * s * dx, 0.0))
            t_a = max(0.0, (v_r - v0) / a_acc)
            t_d = max(0.0, abs(v_r) / a_max)
            t_v = 0.0
        else:
            t_v = (dx - dx_min) / v_r
        return cls(x0, v0, x1, v_r, a_acc, a_dec, t_a, t_v, t_d)

    @property
    def duration(self) -> float:
        """Total time of the move [s]."""
        return self.t_a + self.t_v + self.t_d

    def cruising(self, t: float) -> bool:
        """True while the profile holds its cruise speed (t_a <= t < t_a + t_v)."""
        return self.t_a <= t < self.t_a + self.t_v

    def at(self, t: float) -> ProfileSample:
        """The reference at time t [s] since the start (the target at rest after the end)."""
        if t <= 0.0:
            return ProfileSample(self.x0, self.v0, self.a_acc if self.duration > 0.0 else 0.0)
        if t < self.t_a:
            return ProfileSample(self.x0 + (self.v0 + 0.5 * self.a_acc * t) * t, self.v0 + self.a_acc * t, self.a_acc)
        x_a = self.x0 + 0.5 * (self.v0 + self.v_r) * self.t_a
        t -= self.t_a
        if t < self.t_v:
            return ProfileSample(x_a + self.v_r * t, self.v_r, 0.0)
        t -= self.t_v
        if t < self.t_d:
            # written from the end point, so the profile lands exactly on x1
            left = self.t_d - t
            return ProfileSample(self.x1 + 0.5 * self.a_dec * left * left, -self.a_dec * left, self.a_dec)
        return ProfileSample(self.x1, 0.0, 0.0)
