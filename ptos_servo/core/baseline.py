"""The baseline PTOS is measured against: cascaded position P / velocity PI with a trapezoidal profile.

This is the controller a user would otherwise pick (ODrive's position/velocity cascade with its
trapezoidal trajectory, ros2_control's PID on a planned trajectory). Per sample T, with the
encoder position y [rad] and the set-point r [rad]:

* profile: when r changes, a :class:`~ptos_servo.core.trapezoid.TrapezoidProfile` (a_max,
  v_max) is planned to r: from the measured y at rest if the last profile had ended, else from
  the reference's current position and speed (no jump in the reference mid-move). It gives
  x_ref(t_k), v_ref(t_k) and the feed-forward acceleration a_ff = (v_ref(t_k + T) - v_ref(t_k)) / T,
  the mean acceleration over the coming hold interval (exact on the sampled double integrator).
* velocity from the encoder, as a drive computes it: backward difference
  v_raw = (y_k - y_{k-1}) / T, then a first-order low-pass of cut-off omega_f [rad/s]
  discretised exactly: v_hat += (1 - exp(-omega_f T)) (v_raw - v_hat).
* position loop (P): v_cmd = v_ref_hat + k_pos (x_ref - y), where v_ref_hat is the reference
  speed seen through the same difference and filter as the axis's,
  v_ref_hat += (1 - exp(-omega_f T)) ((x_ref(t_k) - x_ref(t_{k-1})) / T - v_ref_hat): the
  backward difference lags the true speed by T/2 (and the filter by 1/omega_f), and comparing it
  with v_ref(t_k) would turn that lag into a speed error of a_max (T/2 + 1/omega_f) during the
  ramps (the loop would push the axis 0.05 rad ahead of the profile at the defaults); matched,
  the nominal double integrator follows the profile exactly on feed-forward alone.
* velocity loop (PI) with current feed-forward:
  u = k_vel (v_cmd - v_hat) + I + a_ff / b,   I += k_vel (T / T_i) (v_cmd - v_hat),
  anti-windup by conditional integration (I is not updated on a sample whose u saturates in
  the direction the update would push it); u saturates at +-u_max.

Outputs use :class:`~ptos_servo.core.controller.ControlOutput`: v_hat is the filtered speed,
d_hat = -I (the integrator's current is the cascade's estimate of the disturbance, sign as in
(1)), and mode is IDLE before the first sample, PTOS while the profile accelerates or brakes
(reused as "moving"), SPEED_REGULATION while it cruises at v_max, HOLD once it has ended.

Tuning rule (the defaults, :meth:`CascadeParams.tuned`): a_max = alpha b u_max, the
acceleration PTOS assumes (4), so the profile needs alpha u_max of feed-forward and leaves
(1 - alpha) u_max to the loops; velocity-loop crossover omega_c = b k_vel; PI zero
1/T_i = omega_c / 4; position gain k_pos = omega_c / 4 (position loop four times slower than the
velocity loop); no velocity filter (omega_f = inf), see :meth:`CascadeParams.tuned`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

from ptos_servo.core.controller import ControlOutput
from ptos_servo.core.modes import Mode
from ptos_servo.core.trapezoid import TrapezoidProfile
from ptos_servo.errors import ParameterError
from ptos_servo.validation import check_range

#: Velocity-loop crossover of the defaults [rad/s]: the PTOS observer's bandwidth omega_o (23),
#: the same noise budget on the encoder; see :meth:`CascadeParams.tuned`.
DEFAULT_OMEGA_C = 110.0


@dataclass(frozen=True)
class CascadeParams:
    """Cascaded P / PI position controller with trapezoidal profile (SI units).

    Attributes:
        b: plant gain assumed for the feed-forward, rad/(s^2 A) (b = k_t / J).
        u_max: actuator saturation, A.
        T: sample period, s.
        k_pos: position-loop gain, 1/s.
        k_vel: velocity-loop proportional gain, A s/rad.
        T_i: velocity-loop integrator time, s (math.inf: P only).
        omega_f: cut-off of the first-order filter on the differenced encoder speed, rad/s
            (math.inf: the raw backward difference).
        a_max: profile acceleration, rad/s^2.
        v_max: profile speed limit, rad/s (math.inf: triangles only).
        feedforward: add a_ff / b to the current (True) or not.
    """

    b: float = 1120.0
    u_max: float = 1.5
    T: float = 0.002
    k_pos: float = DEFAULT_OMEGA_C / 4.0
    k_vel: float = DEFAULT_OMEGA_C / 1120.0
    T_i: float = 4.0 / DEFAULT_OMEGA_C
    omega_f: float = math.inf
    a_max: float = 0.95 * 1120.0 * 1.5
    v_max: float = math.inf
    feedforward: bool = True

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "feedforward":
                if not isinstance(value, bool):
                    raise ParameterError(f"feedforward = {value!r} must be a bool")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{f.name} = {value!r} must be a number")
            value = float(value)
            object.__setattr__(self, f.name, value)
            may_be_inf = f.name in ("T_i", "omega_f", "v_max")
            if math.isnan(value) or not value > 0.0 or (math.isinf(value) and not may_be_inf):
                allowed = "(0, inf]" if may_be_inf else "(0, inf)"
                raise ParameterError(f"{f.name} = {value!r} is outside the allowed range {allowed}")
        if self.a_max > self.b * self.u_max:
            raise ParameterError(
                f"a_max = {self.a_max!r} is outside the allowed range (0, b u_max = {self.b * self.u_max:g}]"
                " (the profile would need more than the actuator's current)"
            )
        # the sampled loops: the velocity loop's discrete pole 1 - b k_vel T must stay inside
        # the unit circle with margin, the same bound as the PTOS observer (a tenth of 2 pi / T)
        limit = 0.1 * 2.0 * math.pi / self.T
        for name, bandwidth in (("k_vel", self.b * self.k_vel), ("k_pos", self.k_pos)):
            if bandwidth > limit:
                raise ParameterError(
                    f"{name} = {getattr(self, name)!r} is outside the allowed range: its bandwidth "
                    f"{bandwidth:.4g} rad/s exceeds a tenth of the sampling rate ({limit:.4g} rad/s)"
                )

    @property
    def omega_c(self) -> float:
        """Velocity-loop crossover b k_vel [rad/s] (P part, continuous approximation)."""
        return self.b * self.k_vel

    @classmethod
    def tuned(
        cls, omega_c: float = DEFAULT_OMEGA_C, *, b: float = 1120.0, u_max: float = 1.5, alpha: float = 0.95,
        T: float = 0.002, v_max: float = math.inf, **changes: Any,
    ) -> "CascadeParams":
        """The tuning rule of the module docstring for velocity-loop crossover omega_c [rad/s].

        k_vel = omega_c / b, T_i = 4 / omega_c, k_pos = omega_c / 4, omega_f = inf (raw
        backward difference), a_max = alpha b u_max. The default omega_c = omega_o = 110 rad/s
        puts the velocity loop at the PTOS observer's bandwidth; k_pos = 27.5 1/s is then
        close to the PTOS linear zone's k1/k2 = 25.8 1/s. With the PI zero (14 degrees) and
        the hold and difference delays (T in all: 13 degrees) the velocity loop's phase margin
        is about 63 degrees at T = 2 ms. On the nominal double integrator the gains do not
        matter (the feed-forward follows the profile exactly); they are set by the
        robustness cases (b +-25 %, d = +-0.2 A, the PMSM): omega_c = 60 rad/s rejects
        d = +0.2 A too slowly (pi: 0.18 s, 10.6 % overshoot), 150 rad/s overshoots more under
        b +25 % and on the PMSM; a filter omega_f = 4 omega_c adds 1-3 points of overshoot on
        the PMSM, so the cascade gets none (10 000 counts/rev: 0.03 A of quantisation jitter).
        """
        check_range("omega_c", omega_c, 0.0, low_open=True)
        check_range("alpha", alpha, 0.0, 1.0, low_open=True)
        values: dict[str, Any] = dict(
            b=b, u_max=u_max, T=T, k_pos=omega_c / 4.0, k_vel=omega_c / b, T_i=4.0 / omega_c,
            omega_f=math.inf, a_max=alpha * b * u_max, v_max=v_max,
        )
        values.update(changes)
        return cls(**values)

    def replace(self, **changes: Any) -> "CascadeParams":
        """A validated copy with some fields changed."""
        return replace(self, **changes)


class CascadeController:
    """Cascaded position P / velocity PI with trapezoidal profile and current feed-forward.

    The same sampled interface as :class:`~ptos_servo.core.controller.PtosController`:
    :meth:`reset` (y0) and :meth:`step` (y, r) -> ControlOutput, so
    :func:`~ptos_servo.closedloop.simulate.simulate` runs either.
    """

    def __init__(self, params: CascadeParams) -> None:
        self.params = params
        p = params
        self._beta = 1.0 if math.isinf(p.omega_f) else 1.0 - math.exp(-p.omega_f * p.T)
        self._k_int = 0.0 if math.isinf(p.T_i) else p.k_vel * p.T / p.T_i
        self._ff = 1.0 / p.b if p.feedforward else 0.0
        self.reset(0.0)

    @property
    def mode(self) -> Mode:
        """Mode of the last sample (IDLE before the first)."""
        return self._mode

    @property
    def profile(self) -> TrapezoidProfile:
        """The profile being followed."""
        return self._profile

    def reset(self, y0: float) -> None:
        """Start at rest at y0 [rad]: set-point and profile at y0, filter and integrator zeroed."""
        y0 = float(y0)
        self._y_prev = y0
        self._v_hat = 0.0
        self._x_prev = y0
        self._v_ref = 0.0
        self._integral = 0.0
        self._r = y0
        self._profile = TrapezoidProfile.plan(y0, y0, self.params.a_max, self.params.v_max)
        self._t = 0.0  # time since the profile's start [s]
        self._mode = Mode.IDLE

    def step(self, y: float, r: float) -> ControlOutput:
        """One sample: measured position y [rad], set-point r [rad] -> control output."""
        p = self.params
        if self._mode is Mode.IDLE:
            self.reset(y)
        # encoder speed: backward difference, first-order low-pass
        self._v_hat += self._beta * ((y - self._y_prev) / p.T - self._v_hat)
        self._y_prev = y
        if r != self._r:
            moving = self._t < self._profile.duration
            ref = self._profile.at(self._t)
            x0, v0 = (ref.position, ref.speed) if moving else (y, 0.0)
            self._profile = TrapezoidProfile.plan(x0, r, p.a_max, p.v_max, v0)
            self._t = 0.0
            self._r = r
        profile, t = self._profile, self._t
        ref = profile.at(t)
        a_ff = (profile.at(t + p.T).speed - ref.speed) / p.T
        self._t = t + p.T
        # the reference speed seen through the same difference and filter as the axis's
        self._v_ref += self._beta * ((ref.position - self._x_prev) / p.T - self._v_ref)
        self._x_prev = ref.position
        e_v = self._v_ref + p.k_pos * (ref.position - y) - self._v_hat
        u = p.k_vel * e_v + self._integral + a_ff * self._ff
        u_sat = max(-p.u_max, min(p.u_max, u))
        step_i = self._k_int * e_v
        if u == u_sat or (u > u_sat) != (step_i > 0.0):
            self._integral += step_i
        if t >= profile.duration:
            mode = Mode.HOLD
        elif profile.cruising(t) and math.isfinite(p.v_max):
            mode = Mode.SPEED_REGULATION
        else:
            mode = Mode.PTOS
        self._mode = mode
        return ControlOutput(u_sat, u, r - y, self._v_hat, -self._integral, mode)
