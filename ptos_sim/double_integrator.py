"""The paper's nominal plant (1)-(2): a double integrator driven by a saturated current.

    y' = v,   v' = b (sat(u) + d(t))

integrated exactly between samples for a held input u [A]: with constant d the closed form
y(t+h) = y + v h + b (u + d) h^2 / 2, v(t+h) = v + b (u + d) h; with d a function of time
the integrals of d over the interval use Gauss-Legendre quadrature (16 nodes: exact for
d polynomial in t up to degree 31). Optional plant saturation u_max (None: none) and
optional encoder quantisation (counts_per_rev counts per revolution, truncating like a
counter; None: the exact position).
"""

from __future__ import annotations

import math
from typing import Callable, Mapping

import numpy as np

from ptos_servo.errors import ParameterError
from ptos_servo.validation import check_range

Disturbance = float | Callable[[float], float]

_NODES, _WEIGHTS = (tuple(float(x) for x in a) for a in np.polynomial.legendre.leggauss(16))


class DoubleIntegrator:
    """Double integrator (1) implementing :class:`ptos_sim.plant.Plant`.

    Args:
        b: plant gain [rad/(s^2 A)] (may differ from the controller's).
        disturbance: lumped input disturbance d [A], a constant or a function of time [s].
        u_max: plant input saturation [A]; None applies the input as given.
        counts_per_rev: encoder resolution [counts/rev]; None gives the exact position.
    """

    def __init__(
        self,
        b: float = 1120.0,
        disturbance: Disturbance = 0.0,
        u_max: float | None = None,
        counts_per_rev: int | None = None,
    ) -> None:
        check_range("b", b, 0.0, low_open=True)
        if u_max is not None:
            check_range("u_max", u_max, 0.0, low_open=True)
        if counts_per_rev is not None and (isinstance(counts_per_rev, bool) or int(counts_per_rev) != counts_per_rev or counts_per_rev < 1):
            raise ParameterError(f"counts_per_rev = {counts_per_rev!r} must be a positive integer or None")
        if not callable(disturbance) and not math.isfinite(disturbance):
            raise ParameterError(f"disturbance = {disturbance!r} must be finite")
        self.b = float(b)
        self.u_max = u_max
        self.counts_per_rev = counts_per_rev
        self._d = disturbance
        self._quantum = None if counts_per_rev is None else 2.0 * math.pi / counts_per_rev
        self._t = 0.0
        self._y = 0.0
        self._v = 0.0
        self._u = 0.0

    @property
    def time(self) -> float:
        return self._t

    @property
    def position(self) -> float:
        return self._y

    @property
    def speed(self) -> float:
        return self._v

    @property
    def disturbance(self) -> float:
        d = self._d
        return float(d(self._t)) if callable(d) else float(d)

    def reset(self, position: float = 0.0, speed: float = 0.0) -> None:
        self._t = 0.0
        self._y = float(position)
        self._v = float(speed)
        self._u = 0.0

    def advance(self, iq_ref: float, duration: float) -> None:
        """Hold u = iq_ref [A] for duration [s]: exact integration of (1)."""
        h = float(duration)
        if h < 0.0:
            raise ParameterError(f"duration = {duration!r} must be >= 0")
        u = float(iq_ref)
        if self.u_max is not None:
            u = max(-self.u_max, min(self.u_max, u))
        self._u = u
        d = self._d
        if callable(d):
            # int_0^h d and int_0^h (h - s) d(s) ds on Gauss-Legendre nodes
            t0, half = self._t, 0.5 * h
            d_int = 0.0
            d_moment = 0.0
            for x, w in zip(_NODES, _WEIGHTS):
                s = half * (x + 1.0)
                ds = w * half * float(d(t0 + s))
                d_int += ds
                d_moment += (h - s) * ds
            dv = self.b * (u * h + d_int)
            dy = self._v * h + self.b * (0.5 * u * h * h + d_moment)
        else:
            acc = self.b * (u + d)
            dv = acc * h
            dy = (self._v + 0.5 * dv) * h
        self._y += dy
        self._v += dv
        self._t += h

    def encoder_position(self) -> float:
        if self._quantum is None:
            return self._y
        # the tiny offset keeps a position exactly on a count edge on that count despite rounding
        return math.floor(self._y / self._quantum + 1e-9) * self._quantum

    def state(self) -> Mapping[str, float]:
        return {
            "angle": self._y,
            "speed": self._v,
            "iq": self._u,
            "id": 0.0,
            "uq": 0.0,
            "ud": 0.0,
            "electrical_angle": 0.0,
            "load_torque": 0.0,
            "disturbance": self.disturbance,
        }
