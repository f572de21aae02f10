"""Robust PTOS position controller with speed constraint, (3)-(6), (11), (19)-(21), Fig. 2.

One :meth:`PtosController.step` per sample period T: read y [rad] and the set-point r [rad],
update the extended state observer with the control applied over the last sample, and
return the current reference u [A] to hold over the next sample.

Control laws (units: u in A, e in rad, v in rad/s):

* PTOS with disturbance compensation (11): u = k2 (f_p(e) - v_hat) - d_hat, e = r - y,
  f_p(e) = (k1/k2) e for |e| <= y_l, sign(e)(sqrt(2 b alpha u_max |e|) - J_p) otherwise (4).
* Speed regulation (21): u = k_p (sign(e) v_max - v_hat) - d_hat.
* Both saturate at +-u_max (2).

Modes (values match ptos_msgs/ControllerState): IDLE before the first sample, PTOS
(|e| > y_l), HOLD (PTOS law inside the linear zone, |e| <= y_l), SPEED_REGULATION, FAULT
(0 A while the observer stays fed).

Work flow of Fig. 2, as implemented (the only state besides the observer is the direction
sigma in {-1, 0, +1} of an active speed-regulation stage):

* enter speed regulation when the speed predicted for the next sample,
  v_pred = v_hat + b (T + tau) (u_prev + d_hat) (u_prev: the control held over the last
  sample; tau = input_delay: the speed when the next sample's command takes effect),
  reaches v_max towards the target (sign(e) v_pred >= v_max) and |e| > e_m (20);
  sigma = sign(e). The paper switches at |v_hat| >= v_max; checking one sample ahead keeps
  the speed from overshooting v_max by up to b (u_max + |d|) T (3.4 % of 100 rad/s at
  T = 2 ms) and changes the settling times of Table 2 by less than 1 ms;
* stay in it while sign(e) = sigma and |e| > e_m -- a dip of v_hat below v_max does not
  leave it (no chattering between the laws);
* leave it for PTOS when |e| <= e_m (braking and settling), or at once when sign(e) != sigma:
  a *reversal* (a new set-point behind the axis) hands over to PTOS, which brakes at
  u_max and accelerates the other way, entering speed regulation again in the new direction
  once |v_hat| >= v_max with |e| > e_m;
* a *new set-point mid-move* needs no special case: e is recomputed every sample, so a
  farther target keeps (or re-enters) speed regulation and a nearer one within e_m hands
  over to PTOS braking. The |e| > e_m entry condition also prevents re-entry while braking.
"""

from __future__ import annotations

import enum
import math
from typing import NamedTuple

from ptos_servo.core.observer import ExtendedStateObserver
from ptos_servo.core.params import PtosParams


class Mode(enum.IntEnum):
    """Controller mode; the values are the ptos_msgs ControllerState constants."""

    IDLE = 0
    PTOS = 1
    SPEED_REGULATION = 2
    HOLD = 3
    FAULT = 4


class ControlOutput(NamedTuple):
    """Result of one controller sample (SI units)."""

    u_applied: float  # saturated current reference to hold over the next sample [A]
    u_unsaturated: float  # the control law before saturation [A]
    e: float  # position error r - y [rad]
    v_hat: float  # estimated speed [rad/s]
    d_hat: float  # estimated lumped disturbance [A]
    mode: Mode


_IDLE, _PTOS, _SR, _HOLD, _FAULT = Mode.IDLE, Mode.PTOS, Mode.SPEED_REGULATION, Mode.HOLD, Mode.FAULT


def ptos_velocity_profile(e: float, params: PtosParams) -> float:
    """f_p(e) of (4) [rad/s] for a position error e [rad].

    The reference form of the profile; :meth:`PtosController.step` inlines it with
    precomputed floats for speed (the tests check the two agree).
    """
    if abs(e) <= params.y_l:
        return params.k1 / params.k2 * e
    return math.copysign(math.sqrt(2.0 * params.b * params.alpha * params.u_max * abs(e)) - params.J_p, e)


class PtosController:
    """Robust PTOS with extended state observer and speed-regulation stage."""

    def __init__(self, params: PtosParams) -> None:
        #: The extended state observer (read its estimates; do not step or replace it).
        self.observer = ExtendedStateObserver(params)
        self._observer = self.observer
        self._load(params)
        self._u_prev = 0.0
        self._sigma = 0.0
        self._r = 0.0
        self._mode = _IDLE

    def _load(self, params: PtosParams) -> None:
        self._params = params
        self._k1 = params.k1
        self._k2 = params.k2
        self._lin = params.k1 / params.k2
        self._two_b_alpha_u = 2.0 * params.b * params.alpha * params.u_max
        self._J_p = params.J_p
        self._y_l = params.y_l
        self._u_max = params.u_max
        self._v_max = params.v_max
        self._k_p = params.k_p
        self._e_m = params.e_m
        self._limited = params.speed_limited
        self._bT = params.b * (params.T + params.input_delay)  # prediction horizon T + tau

    @property
    def params(self) -> PtosParams:
        """The parameters in use."""
        return self._params

    def set_params(self, params: PtosParams) -> None:
        """Swap parameters between two samples.

        The observer is redesigned for the new (b, T, omega_o, variant) but keeps its estimates
        v_hat, d_hat and last position, which are physical quantities, so the next sample
        continues without a jump. The last applied u is kept (it was applied). An active
        speed-regulation stage is kept if the new v_max is finite and dropped otherwise.
        """
        self._observer.configure(params)
        self._load(params)
        if not self._limited:
            self._sigma = 0.0

    @property
    def mode(self) -> Mode:
        """Mode of the last sample (IDLE before the first)."""
        return self._mode

    def reset(self, y0: float) -> None:
        """Start at rest at position y0 [rad]: estimates zeroed, set-point r = y0, u = 0."""
        self._observer.reset(y0)
        self._u_prev = 0.0
        self._sigma = 0.0
        self._r = float(y0)
        self._mode = _IDLE

    def step(self, y: float, r: float) -> ControlOutput:
        """One sample: measured position y [rad], set-point r [rad] -> control output.

        The first call after construction starts the observer at y (as :meth:`reset`).
        """
        obs = self._observer
        if self._mode is _IDLE:
            obs.reset(y)
            self._u_prev = 0.0
        v_hat, d_hat = obs.update(y, self._u_prev)
        e = r - y
        self._r = r
        abs_e = e if e >= 0.0 else -e
        mode = _PTOS
        if self._limited:
            sigma = self._sigma
            direction = 1.0 if e > 0.0 else -1.0
            if sigma != 0.0 and (sigma != direction or abs_e <= self._e_m):
                sigma = 0.0
            elif (
                sigma == 0.0
                and abs_e > self._e_m
                and (v_hat + self._bT * (self._u_prev + d_hat)) * direction >= self._v_max
            ):
                sigma = direction
            self._sigma = sigma
            if sigma != 0.0:
                mode = _SR
                u = self._k_p * (sigma * self._v_max - v_hat) - d_hat
        if mode is _PTOS:
            if abs_e <= self._y_l:
                mode = _HOLD
                f_p = self._lin * e
            elif e > 0.0:
                f_p = math.sqrt(self._two_b_alpha_u * e) - self._J_p
            else:
                f_p = self._J_p - math.sqrt(-self._two_b_alpha_u * e)
            u = self._k2 * (f_p - v_hat) - d_hat
        u_max = self._u_max
        u_sat = u_max if u > u_max else (-u_max if u < -u_max else u)
        self._u_prev = u_sat
        self._mode = mode
        return ControlOutput(u_sat, u, e, v_hat, d_hat, mode)

    def step_fault(self, y: float | None = None, r: float | None = None) -> ControlOutput:
        """Output 0 A (mode FAULT) while keeping the observer fed.

        y [rad] is the measurement if one arrived, or None (e.g. encoder timeout): the observer
        then advances on its model's prediction, so its estimates stay consistent with the
        0 A actually applied. Any speed-regulation stage is dropped; the next :meth:`step`
        resumes normally from the observer's state.
        """
        obs = self._observer
        if self._mode is _IDLE and y is not None:
            obs.reset(y)
            self._u_prev = 0.0
        v_hat, d_hat = obs.update(y, self._u_prev)
        if r is not None:
            self._r = float(r)
        y_now = obs.position if y is None else y
        self._u_prev = 0.0
        self._sigma = 0.0
        self._mode = _FAULT
        return ControlOutput(0.0, 0.0, self._r - y_now, v_hat, d_hat, _FAULT)
