"""The PMSM plant: motor (22) with its 20 kHz current loops, inverter, encoder and load.

:class:`PmsmPlant` implements :class:`ptos_sim.plant.Plant`. The position controller
holds i_q* over its sample period; :meth:`PmsmPlant.advance` runs the drive's current
loops (:mod:`ptos_sim.current_loop`) tick by tick over that interval, each tick integrating
the motor (:mod:`ptos_sim.motor`) over T_s = 1/f_s with the inverter's limited voltages
held. Load torque and Coulomb friction are sampled once per tick.

The true equivalent disturbance of (1) reported by the plant is
    d = −(k_b ω_r + T_L + T_f) / k_t   [A],   T_f = T_c·sign(ω_r)
(the paper's mapping of (22) onto (1), with the optional Coulomb friction T_c added).
Friction has no stiction model: at rest with |k_t i_q − T_L| < T_c the rotor chatters
by at most T_c·T_s/J (≈ 4 mrad/s for T_c = 0.05 N·m) instead of sticking.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from ptos_servo.errors import ParameterError
from ptos_sim.current_loop import DriveState, LoopCoefficients, run_ticks
from ptos_sim.encoder import Encoder
from ptos_sim.inverter import any_true
from ptos_sim.load import LoadFunction, as_load
from ptos_sim.motor import MotorCoefficients
from ptos_sim.params import PmsmConfig, check_range

TWO_PI = 2.0 * math.pi


class PmsmPlant:
    """One simulated PMSM servo axis (the paper's rig by default).

    ``load`` overrides ``config.load_torque``: a torque [N·m] or a function (t, ω_r) -> T_L
    (see :mod:`ptos_sim.load`). ``substeps`` > 1 integrates the motor with a finer step
    than the current loop's period (for accuracy checks; 1 is accurate, see motor.py).
    ``speed_held`` drives the rotor at its reset speed by an ideal dynamometer (a locked
    rotor at speed 0): the electrical side and the current loops run, ω̇_r = 0.
    """

    def __init__(
        self,
        config: PmsmConfig | None = None,
        load: float | LoadFunction | None = None,
        substeps: int = 1,
        speed_held: bool = False,
    ) -> None:
        self.config = config or PmsmConfig()
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ParameterError(f"substeps = {substeps!r}: must be an integer >= 1")
        self.substeps = substeps
        motor = self.config.motor
        self.load: LoadFunction = as_load(self.config.load_torque if load is None else load)
        self.encoder = Encoder(self.config.encoder)
        self._motor = MotorCoefficients.of(motor)
        self._loop = LoopCoefficients.of(self.config.current_loop, motor)
        self._k_t, self._k_b, self._psi = motor.k_t, motor.k_b, motor.psi
        self._pole_pairs = motor.pole_pairs
        self._h = self.config.current_loop.period
        self.speed_held = bool(speed_held)
        if self.speed_held:
            self._motor = self._motor.with_speed_held()
        self._torque = external_torque(self.load, motor.coulomb, _sign)
        self._x = DriveState()
        self._ticks = 0
        self._requested = 0.0

    # --- the Plant protocol -------------------------------------------------------------

    @property
    def time(self) -> float:
        """Simulated time since the last reset [s] (a whole number of current-loop ticks)."""
        return self._ticks * self._h

    @property
    def position(self) -> float:
        """True rotor angle θ_r [rad]."""
        return self._x.theta

    @property
    def speed(self) -> float:
        """True rotor speed ω_r [rad/s]."""
        return self._x.omega_r

    @property
    def disturbance(self) -> Any:
        """d = −(k_b ω_r + T_L + T_f)/k_t [A] at the present time and speed."""
        w = self._x.omega_r
        return -(self._k_b * w + self._torque(self.time, w)) / self._k_t

    @property
    def torque(self) -> Any:
        """Electromagnetic torque T_e = 1.5 p ψ i_q = k_t i_q [N·m] (amplitude-invariant dq)."""
        return 1.5 * self._pole_pairs * self._psi * self._x.i_q

    def reset(self, position: float = 0.0, speed: float = 0.0) -> None:
        """Rotor at ``position`` [rad] and ``speed`` [rad/s], currents and PID memories zero."""
        check_range("position", position)
        check_range("speed", speed)
        self._x = DriveState(theta=float(position), omega_r=float(speed))
        self._ticks = 0
        self._requested = 0.0
        self.encoder.reset()

    def advance(self, iq_ref: float, duration: float) -> None:
        """Hold i_q* = ``iq_ref`` [A] for ``duration`` [s]: run the current-loop ticks that
        start in that interval (durations that are not whole ticks carry over)."""
        check_range("iq_ref", iq_ref)
        self._advance(float(iq_ref), duration)

    def _advance(self, iq_ref: Any, duration: float) -> None:
        """Run the ticks due after ``duration`` more seconds with a validated reference."""
        check_range("duration", duration, 0.0)
        self._requested += duration
        n = round(self._requested / self._h) - self._ticks
        if n <= 0:
            return
        run_ticks(
            self._x,
            iq_ref,
            n,
            self.time,
            self._h,
            self._motor,
            self._loop,
            self._torque,
            self.substeps,
        )
        self._ticks += n

    def encoder_position(self) -> float:
        """The encoder's reading of θ_r [rad] (quantised, plus noise if configured)."""
        return self.encoder.measure(self._x.theta)

    def state(self) -> dict[str, Any]:
        """Snapshot for the MotorState message (SI units)."""
        x = self._x
        return {
            "angle": x.theta,
            "speed": x.omega_r,
            "iq": x.i_q,
            "id": x.i_d,
            "uq": x.u_q,
            "ud": x.u_d,
            "electrical_angle": (self._pole_pairs * x.theta) % TWO_PI,
            "load_torque": self.load(self.time, x.omega_r),
            "disturbance": self.disturbance,
        }


def _sign(x: float) -> int:
    return (x > 0) - (x < 0)


def external_torque(load: LoadFunction, t_c: Any, sign: Callable[[Any], Any]) -> LoadFunction:
    """T_ext(t, ω_r) = T_L(t, ω_r) + T_c sign(ω_r) [N·m]; the load itself when T_c = 0."""
    if not any_true(t_c):
        return load

    def with_friction(t: float, omega_r: Any) -> Any:
        return load(t, omega_r) + t_c * sign(omega_r)

    return with_friction
