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

* hand-over distance (a change to (20), see :func:`handover_distance`):
  e_h = min(e_m, e_v), e_m = v_m^2/(2 b alpha u_max) + y_l of (20) and e_v the error at which
  the PTOS profile equals v_m on the branch it lies on, |f_p(e_v)| = v_m:
  e_v = v_m k2/k1 for v_m <= J_p (linear branch), e_v = (v_m + J_p)^2/(2 b alpha u_max)
  otherwise (nonlinear branch). The paper hands over at e_m, where
  f_p(e_m) = sqrt(v_m^2 + 4 J_p^2) - J_p; that exceeds v_m for v_m < 1.5 J_p (46 rad/s with the
  paper's gains), so the PTOS law accelerated again after the speed stage (v_m = 5 rad/s
  peaked at 21.7 rad/s). e_v < e_m exactly when v_m < 1.5 J_p, so e_h = e_m (the paper's
  (20), Table 2 unchanged) for v_m >= 1.5 J_p and e_h = e_v below: PTOS then takes over
  where its reference speed equals v_m and only decreases from there;
* enter speed regulation when the speed predicted for the next sample reaches v_max towards
  the target, sign(e) v_pred >= v_max, and |e| > e_h; sigma = sign(e). Two predictions are
  checked, v_pred = v_hat + b (T + f) (u + d_hat) (input_delay = m T + f: the speed when the
  next sample's command takes effect, from the state predicted m T ahead, see "Input delay"
  below) with u = u_prev (the control held over the last
  sample; the paper switches at |v_hat| >= v_max, checking one sample ahead keeps the speed
  from overshooting v_max by up to b (u_max + |d|) T, 3.4 % of 100 rad/s at T = 2 ms) and
  with u = the saturated PTOS control of this sample (so that one sample of PTOS at u_max,
  b u_max T = 3.4 rad/s, cannot carry the speed past a small v_max, e.g. from rest towards
  v_m = 1 rad/s). During an acceleration at u_max the two agree, so Table 2 is unchanged;
* stay in it while sign(e) = sigma and |e| > e_h -- a dip of v_hat below v_max does not
  leave it (no chattering between the laws);
* leave it for PTOS when |e| <= e_h (braking and settling), or at once when sign(e) != sigma:
  a *reversal* (a new set-point behind the axis) hands over to PTOS, which brakes at
  u_max and accelerates the other way, entering speed regulation again in the new direction
  once the predicted speed reaches v_max with |e| > e_h;
* a *new set-point mid-move* needs no special case: e is recomputed every sample, so a
  farther target keeps (or re-enters) speed regulation and a nearer one within e_h hands
  over to PTOS braking. The |e| > e_h entry condition also prevents re-entry while braking.

Current-loop lag (``tau_i`` > 0; 0 is the paper's model, bit for bit). The drive's current
i follows its reference u as a first-order lag, i' = (u - i)/tau_i, so the plant is
y' = v, v' = b (i + d). The controller runs that model itself (i_hat, exact over a sample
with u held: i_hat[k+1] = u[k] + a (i_hat[k] - u[k]), a = e^{-T/tau_i}) and uses it twice:

* the observer gets the lag's known extra motion over the last sample, E q with
  q = i_hat[k-1] - u[k-1], E_v = b tau_i (1 - a), E_y = b tau_i (T - tau_i (1 - a)):
  w_hat += G_q q, G_q = [E_v - L_v E_y, -L_d E_y] (the observer's known-input term,
  :class:`~ptos_servo.core.observer.ExtendedStateObserver`; the ZOH observer's poles and
  gain L are unchanged, the lag state is known, not estimated);
* the speed stage works on the lag-compensated speed z = v + b tau_i (i + d), estimated as
  z_hat = v_hat + b tau_i (i_hat + d_hat). Its derivative is z' = b (i + d) + b (u - i)
  = b (u + d): z obeys the double integrator (1) in u exactly, and z = v at constant speed
  (i = -d). So (21) and the entry prediction are the paper's with v_hat replaced by z_hat:
  u = k_p (sign(e) v_m - z_hat) - d_hat, z_pred = z_hat + b T (u + d_hat). With z rising
  monotonically to v_m, v = z - b tau_i (i + d) <= z while the axis accelerates, and v's
  maximum (where i + d = 0) equals z <= v_m: the lag cannot carry the speed past v_m.
  b tau_i (i_hat + d_hat) is the speed still to come from the current already commanded.

PTOS (11) keeps v_hat (the paper's law; only the observer's estimates gain the lag model).

Input delay (``input_delay`` = m T + f, m whole periods, 0 <= f < T; 0 is the paper's model,
bit for bit). The observer models the delayed plant exactly (:mod:`ptos_servo.core.observer`).
With m >= 1 (a fieldbus: a synchronous command acts at the next SYNC) the m commands in
flight u[k-m] .. u[k-1] act before this sample's does, so the law acts on the state predicted
m T ahead (:meth:`PtosController._predict`): e_p = r - y_p, v_p, z_p from the estimates, the
disturbance estimate and the commands in flight, exact on the plant (1). From there the
command acts after f, as without whole periods; on an exactly delayed double integrator with
f = 0 the loop is then the undelayed one shifted by m T.

Current deficit of the drive (``kappa_i`` > 0; 0 is the paper's model, bit for bit; a change to
the speed stage (21) and its entry prediction only). A PI current loop without back-EMF
feed-forward (the paper's drive, Table 1) must ramp its integral with the back-EMF p psi omega_r
while the axis accelerates, so its current trails the reference by a deficit
delta = kappa_i v', kappa_i = p psi / (k_i f_s) [A s^2/rad] (0.1395/b for the paper's drive):
the plant is v' = b (i - delta + d) of (1) with the drive's gain b / (1 + kappa_i b) = 0.877 b
while it accelerates and b at constant speed. The observer (9)-(10), told i (not i - delta),
books -delta in d_hat (-0.19 A at u_max); the law's -d_hat of (21) then kept feeding it after the
acceleration stopped: +1.7...4.0 % over v_m. The speed stage therefore

* corrects the estimates by superposition to those of the same observer told i - delta (the
  observer is linear): s[k] = F s[k-1] - G delta[k-1], v_s = v_hat + s_v, d_s = d_hat + s_d
  (F, G = G0 + G1 the observer's own matrices; delta held over the sample), so d_s estimates d
  without the deficit;
* models delta over the next sample quasi-statically from the acceleration it causes,
  delta = kappa_i b (i_m + d_s) / (1 + kappa_i b), i_m the mean modelled current over the
  sample (u, or with tau_i u + (i_hat - u) tau_i (1 - a)/T);
* runs (21) and the entry prediction on the drive's gain: u = k_p (1 + kappa_i b)
  (sign(e) v_m - z) - d_s (the loop's gain b k_p as designed), z = v_s + b tau_i (i_hat - delta
  + d_s) (v_s without tau_i), z_pred = z + b T (u + d_s) / (1 + kappa_i b).

PTOS (11) keeps the observer's v_hat, d_hat (v_max = inf: Fig. 9 unchanged to the bit). Measured
on the simulated paper's drive (with tau_i): peak <= +1.2 % for v_max = 2...100 rad/s, pi...16pi
(no load; <= 2 % with loads up to rated, test_core_current_deficit.py; +1.7...4.0 % without
kappa_i); at 1 rad/s the rig's encoder (3.2 counts a sample) rippled the cruising speed by
+2.3...3.2 %, as on the double integrator with that encoder.

Encoder quantisation (``encoder_resolution`` q > 0; 0 is the paper's model, bit for bit): the
speed stage uses v_m' = v_m - Delta_q instead of v_m in (21), in its entry check and in the
hand-over distance e_h, Delta_q = (q/2) sum |h_k| the worst-case true-speed excursion that a
measurement error in [0, q) can cause in the speed loop (21) with the observer on the nominal
plant (1) (h: that loop's impulse response from the encoder to v;
:func:`ptos_servo.core.sampled.quantization_margin`): 0.071 rad/s for the rig's 10 000
counts/rev, so the cruise at v_m = 1 rad/s is 7 % slower and the peak stays <= v_m + 2 %.

Why the peak stays at v_max: for |e| <= e_h <= e_v the PTOS reference |f_p(e)| <= v_m, and an
unsaturated PTOS sample gives v_pred = v_hat + b T k2 (f_p - v_hat), between v_hat and f_p
(b T k2 = 0.13 < 1); the speed stage gives v_hat + b T k_p (v_m - v_hat) <= v_m
(b T k_p = 0.22 < 1). Up to the observer's error the speed never exceeds v_m (tested for
v_m from 1 to 150 rad/s on the double integrator, on a first-order current-lag plant with
tau_i, and on the PMSM with tau_i when its current loop decouples the back-EMF). On the
paper's PMSM drive (no decoupling) the PI loop's deficit needs kappa_i too (above; doc/control-core.md,
"The drive model").
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ptos_servo.core.modes import Mode
from ptos_servo.core.observer import (TIMING_TOLERANCE, ExtendedStateObserver, SampleTiming,
                                      current_lag, input_motion)
from ptos_servo.core.params import PtosParams
from ptos_servo.core.sampled import delay_split
from ptos_servo.core.speed_stage import deficit_terms, speed_target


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


def handover_distance(params: PtosParams) -> float:
    """Error e_h [rad] at which the speed stage hands over to PTOS: min(e_m, e_v).

    e_m = v_m^2/(2 b alpha u_max) + y_l is (20); e_v solves |f_p(e_v)| = v_m on the branch of
    (4) it lies on: e_v = v_m k2/k1 if v_m <= J_p, else (v_m + J_p)^2 / (2 b alpha u_max).
    e_v takes the speed the stage regulates to, v_m - Delta_q
    (:func:`~ptos_servo.core.speed_stage.speed_target`; v_m with an exact encoder), e_m the
    parameter v_m (the longer braking distance). ``math.inf`` without a speed limit. See the
    module docstring for why.
    """
    if not params.speed_limited:
        return math.inf
    v_m = speed_target(params)
    if v_m <= params.J_p:
        e_v = v_m * params.k2 / params.k1
    else:
        e_v = (v_m + params.J_p) ** 2 / (2.0 * params.b * params.alpha * params.u_max)
    return min(params.e_m, e_v)


def current_lag_terms(params: PtosParams) -> tuple[float, float]:
    """(a, b tau_i) of the current-lag model for ``params`` (0 for tau_i = 0): the modelled
    current advances as i_hat[k+1] = u[k] + a (i_hat[k] - u[k]), a = e^{-T/tau_i}
    (:func:`~ptos_servo.core.observer.current_lag`); b tau_i [rad/s per A] weights the speed
    still to come. The observer's term of the lag is the observer's (its ``lag_gain``)."""
    return current_lag(params.b, params.T, params.tau_i).a, params.b * params.tau_i


class PtosController:
    """Robust PTOS with extended state observer and speed-regulation stage."""

    def __init__(self, params: PtosParams) -> None:
        #: The extended state observer (read its estimates; do not step or replace it).
        self.observer = ExtendedStateObserver(params)
        self._load(params)
        self._u_prev = 0.0
        self._i_hat = 0.0
        self._def_v = self._def_d = self._delta = 0.0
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
        self._v_max = speed_target(params)  # v_m - Delta_q (encoder quantisation), v_m by default
        self._e_h = handover_distance(params)
        self._limited = params.speed_limited
        self._lagged = params.tau_i > 0.0
        self._lag_a, self._b_tau_i = current_lag_terms(params)
        self._whole = delay_split(params.T, params.input_delay)[0]
        self._lead_whole = self._whole * params.T  # m T, the predictor's horizon [s]
        self._load_deficit(params)

    def _load_deficit(self, params: PtosParams) -> None:
        """Constants of the speed stage's current-deficit model (kappa_i; module docstring)."""
        terms = deficit_terms(params)
        self._deficit = terms.kb > 0.0
        # bT_s: b (T + tau) / (1 + kappa_i b), the prediction horizon T + tau on the drive's gain
        self._kb, self._one_kb, self._bT_s, self._k_p_s, self._lag_mean = terms
        f, g0, _ = self.observer.matrices
        g = g0 + self.observer.g1  # the deficit is held over the whole sample
        self._def_f = (float(f[0, 0]), float(f[0, 1]), float(f[1, 0]), float(f[1, 1]))
        self._def_g = (float(g[0]), float(g[1]))
        if not self._deficit:
            self._def_v = self._def_d = self._delta = 0.0

    @property
    def params(self) -> PtosParams:
        """The parameters in use."""
        return self._params

    def set_params(self, params: PtosParams) -> None:
        """Swap parameters between two samples.

        The observer is redesigned for the new (b, T, omega_o, variant) but keeps its estimates
        v_hat, d_hat and last position, which are physical quantities, so the next sample
        continues without a jump. The last applied u is kept (it was applied). An active
        speed-regulation stage is kept if the new v_max is finite and dropped otherwise. The
        modelled current i_hat is kept; switching the lag model on takes it as settled at u.
        """
        self.observer.configure(params)
        was_lagged = self._lagged
        self._load(params)
        if not self._limited:
            self._sigma = 0.0
        if self._lagged and not was_lagged:
            self._i_hat = self._u_prev  # not tracked without the lag: taken as settled

    @property
    def mode(self) -> Mode:
        """Mode of the last sample (IDLE before the first)."""
        return self._mode

    def reset(self, y0: float) -> None:
        """Start at rest at position y0 [rad]: estimates zeroed, set-point r = y0, u = 0."""
        self.observer.reset(y0)
        self._u_prev = 0.0
        self._i_hat = 0.0
        self._def_v = self._def_d = self._delta = 0.0
        self._sigma = 0.0
        self._r = float(y0)
        self._mode = _IDLE

    def step(self, y: float, r: float, timing: SampleTiming | None = None) -> ControlOutput:
        """One sample: measured position y [rad], set-point r [rad] -> control output.

        ``timing``: the measured interval since the last sample and the command as it acted
        over it (``sample_timing = "measured"``; :class:`~ptos_servo.core.observer.SampleTiming`),
        for the observer and the modelled current; None: the nominal T and input_delay.
        The first call after construction starts the observer at y (as :meth:`reset`).
        """
        obs = self.observer
        if self._mode is _IDLE:
            obs.reset(y)
            self._u_prev = 0.0
            self._i_hat = 0.0
            self._def_v = self._def_d = self._delta = 0.0
        if timing is not None and not self._nominal(timing):
            v_hat, d_hat = self._observe_measured(y, timing)
        elif self._lagged:
            v_hat, d_hat = self._observe_lagged(y, self._u_prev)
        else:
            v_hat, d_hat = obs.update(y, self._u_prev)
        # the speed stage's estimates: the observer's, corrected for the known deficit
        v_s, d_s = self._deficit_corrected(v_hat, d_hat) if self._deficit else (v_hat, d_hat)
        z = v_s + self._b_tau_i * (self._i_hat - self._delta + d_s) if self._lagged else v_s
        e = e_out = r - y
        if self._whole:
            e, v_hat_law, z = self._predict(e, v_hat, d_hat, z, d_s)
        elif timing is not None and timing.lead > 0.0:
            e, v_hat_law, z = self._lead(timing.lead, e, v_hat, d_hat, z, d_s)
        else:
            v_hat_law = v_hat
        self._r = r
        abs_e = e if e >= 0.0 else -e
        u_max = self._u_max
        sigma = 0.0
        law = None
        if self._limited:
            sigma = self._sigma
            direction = 1.0 if e > 0.0 else -1.0
            if sigma != 0.0 and (sigma != direction or abs_e <= self._e_h):
                sigma = 0.0
            elif sigma == 0.0 and abs_e > self._e_h:
                v_held = z + self._bT_s * (self._u_prev + d_s)
                if v_held * direction >= self._v_max:
                    sigma = direction
                else:
                    law = self._ptos_law(e, abs_e, v_hat_law, d_hat)
                    u_next = u_max if law[0] > u_max else (-u_max if law[0] < -u_max else law[0])
                    if (z + self._bT_s * (u_next + d_s)) * direction >= self._v_max:
                        sigma = direction
            self._sigma = sigma
        if sigma != 0.0:
            mode = _SR
            u = self._k_p_s * (sigma * self._v_max - z) - d_s
        else:
            u, mode = law if law is not None else self._ptos_law(e, abs_e, v_hat_law, d_hat)
        u_sat = u_max if u > u_max else (-u_max if u < -u_max else u)
        if self._deficit:
            self._next_deficit(u_sat, d_s)
        self._u_prev = u_sat
        self._mode = mode
        return ControlOutput(u_sat, u, e_out, v_hat, d_hat, mode)

    def _lead(self, lead: float, e: float, v_hat: float, d_hat: float, z: float,
              d_s: float) -> tuple[float, float, float]:
        """(e, v_hat, z) predicted ``lead`` [s] ahead, to when this sample's command acts
        (measured sample timing): the command before it acts until then, on the plant (1)
        with the estimated disturbance (and the modelled current lag):
        y += v_hat lead + b lead^2/2 d_hat + Y, v_hat += b lead d_hat + V (Y, V of
        :func:`~ptos_servo.core.observer.input_motion`), z += b lead (u_prev + d_s)."""
        p = self._params
        motion_y, motion_v, _ = input_motion(p.b, SampleTiming(lead, ((0.0, self._u_prev),)),
                                             p.tau_i, self._i_hat)
        b_lead = p.b * lead
        e -= v_hat * lead + 0.5 * b_lead * lead * d_hat + motion_y
        return e, v_hat + b_lead * d_hat + motion_v, z + b_lead * (self._u_prev + d_s)

    def _predict(self, e: float, v_hat: float, d_hat: float, z: float,
                 d_s: float) -> tuple[float, float, float]:
        """(e, v_hat, z) predicted m T ahead (input_delay = m T + f, m >= 1), to when the
        commands in flight u[k-m] ... u[k-1] have acted: y_p = y + m T v_hat +
        b (m T)^2/2 d_hat + Y, v_p = v_hat + b m T d_hat + V, z_p = z + b m T d_s + V
        (Y, V: :meth:`~ptos_servo.core.observer.ExtendedStateObserver.flight_motion`). With
        the current lag (tau_i > 0, f = 0) Y, V and the current i_p at t_k + m T come through
        the lag from i_hat, and z_p = v_p + b tau_i (i_p + d_s)."""
        motion_y, motion_v, i_end = self.observer.flight_motion(self._i_hat)
        lead = self._lead_whole
        b_lead = self._params.b * lead
        e -= v_hat * lead + 0.5 * b_lead * lead * d_hat + motion_y
        v_p = v_hat + b_lead * d_hat + motion_v
        if self._lagged:  # the lag-compensated speed from the predicted speed and current
            return e, v_p, v_p + self._b_tau_i * (i_end + d_s)
        return e, v_p, z + b_lead * d_s + motion_v

    def acting_timing(self) -> SampleTiming:
        """The commands acting over the interval that ends at the next sample under the
        nominal timing (:meth:`ExtendedStateObserver.acting_timing`)."""
        return self.observer.acting_timing(self._u_prev)

    def _observe_lagged(self, y: float | None, u_prev: float) -> tuple[float, float]:
        """Observer update with the current-lag model's known input q = i_hat[k-1] - u_a [A]
        (the observer's term G_q q), u_a the command acting over the last sample (u[k-1]
        without a delay, u[k-1-m] with m whole periods); advances i_hat to this sample."""
        u_acting = self.observer.acting(u_prev)[0]
        q = self._i_hat - u_acting
        estimates = self.observer.update(y, u_prev, q)
        self._i_hat = u_acting + self._lag_a * q
        return estimates

    def _nominal(self, timing: SampleTiming) -> bool:
        """Whether ``timing`` is the nominal one: dt = T and the commands acting at their
        nominal instants (u_prev from input_delay after the last sample, before it the one
        the observer keeps), within TIMING_TOLERANCE."""
        p = self._params
        if abs(timing.dt - p.T) > TIMING_TOLERANCE:
            return False
        commands = timing.commands
        if self._lagged and p.input_delay > 0.0:  # no nominal recursion of the pair
            return False
        if p.input_delay == 0.0:
            return len(commands) == 1 and commands[0][1] == self._u_prev
        return (len(commands) == 2 and commands[1][1] == self._u_prev
                and commands[0][1] == self.observer.command_before
                and abs(commands[1][0] - p.input_delay) <= TIMING_TOLERANCE)

    def _observe_measured(self, y: float, timing: SampleTiming) -> tuple[float, float]:
        """Observer update over the measured interval with the command as it acted
        (:func:`~ptos_servo.core.observer.input_motion`); advances i_hat with the lag."""
        tau_i = self._params.tau_i
        motion_y, motion_v, i_end = input_motion(self._params.b, timing, tau_i, self._i_hat)
        if self._lagged:
            self._i_hat = i_end
        return self.observer.update_measured(y, timing.dt, motion_y, motion_v, self._u_prev)

    def _deficit_corrected(self, v_hat: float, d_hat: float) -> tuple[float, float]:
        """(v_hat + s_v, d_hat + s_d): the estimates of an observer told the drive's current
        u - delta, by superposition: s[k] = F s[k-1] - G delta[k-1] (F, G the observer's,
        G = G0 + G1: delta is held over the whole sample) [rad/s, A]."""
        f00, f01, f10, f11 = self._def_f
        g_v, g_d = self._def_g
        s_v, s_d, delta = self._def_v, self._def_d, self._delta
        self._def_v = f00 * s_v + f01 * s_d - g_v * delta
        self._def_d = f10 * s_v + f11 * s_d - g_d * delta
        return v_hat + self._def_v, d_hat + self._def_d

    def _next_deficit(self, u_sat: float, d_s: float) -> None:
        """delta over the next sample [A]: kappa_i times the acceleration b (i - delta + d),
        delta = kappa_i b (i + d_s) / (1 + kappa_i b), i the mean modelled current."""
        i_mean = u_sat + (self._i_hat - u_sat) * self._lag_mean
        self._delta = self._kb * (i_mean + d_s) / self._one_kb

    def _ptos_law(self, e: float, abs_e: float, v_hat: float, d_hat: float) -> tuple[float, Mode]:
        """(11) with f_p of (4) inlined: (u [A] before saturation, HOLD or PTOS)."""
        if abs_e <= self._y_l:
            return self._k2 * (self._lin * e - v_hat) - d_hat, _HOLD
        if e > 0.0:
            f_p = math.sqrt(self._two_b_alpha_u * e) - self._J_p
        else:
            f_p = self._J_p - math.sqrt(-self._two_b_alpha_u * e)
        return self._k2 * (f_p - v_hat) - d_hat, _PTOS

    def step_fault(self, y: float | None = None, r: float | None = None) -> ControlOutput:
        """Output 0 A (mode FAULT) while keeping the observer fed.

        y [rad] is the measurement if one arrived, or None (e.g. encoder timeout): the observer
        then advances on its model's prediction, so its estimates stay consistent with the
        0 A actually applied. Any speed-regulation stage is dropped; the next :meth:`step`
        resumes normally from the observer's state.
        """
        obs = self.observer
        if self._mode is _IDLE and y is not None:
            obs.reset(y)
            self._u_prev = 0.0
            self._i_hat = 0.0
            self._def_v = self._def_d = self._delta = 0.0
        if self._lagged:
            v_hat, d_hat = self._observe_lagged(y, self._u_prev)
        else:
            v_hat, d_hat = obs.update(y, self._u_prev)
        if self._deficit:
            self._next_deficit(0.0, self._deficit_corrected(v_hat, d_hat)[1])
        if r is not None:
            self._r = float(r)
        y_now = obs.position if y is None else y
        self._u_prev = 0.0
        self._sigma = 0.0
        self._mode = _FAULT
        return ControlOutput(0.0, 0.0, self._r - y_now, v_hat, d_hat, _FAULT)
