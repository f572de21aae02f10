"""Average-value SVPWM inverter: the voltage-vector limit of the drive.

Over one PWM period the inverter applies, on average, the commanded dq voltage vector as
long as it lies inside the circle inscribed in the SVPWM hexagon, |u_dq| ≤ V_dc/√3 (linear
modulation, no over-modulation). A command outside the circle is limited with **d-axis
priority**, as field-oriented drives do:

    u_d' = clip(u_d, ±u_max),   u_q' = clip(u_q, ±sqrt(u_max² − u_d'²))

so the d loop keeps i_d at 0 and the q axis gets the remaining voltage. (A direction-
preserving scaling would let the d loop lose authority under saturation and settle at
i_d > 0, which strengthens the field and cuts the achievable i_q at high speed far below
the i_d = 0 value; d priority reaches it.) Switching ripple and dead time are not
modelled.

The functions work on floats (the single motor's hot path) and on numpy arrays (the
batch) alike: they use arithmetic and comparisons only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    import numpy as np

Num = TypeVar("Num", float, "np.ndarray")


def clip_symmetric(x: Num, limit: Any) -> Num:
    """x limited to [−limit, limit] (limit ≥ 0), element-wise for arrays."""
    return x - (x > limit) * (x - limit) - (x < -limit) * (x + limit)


def limit_voltage(u_d: Num, u_q: Num, u_max: Any) -> tuple[Num, Num, Any, Any]:
    """Return (u_d', u_q', saturated_d, saturated_q) [V]: the command limited to
    |u_dq| ≤ ``u_max`` with d priority. The flags say which axis was cut (for anti-windup).
    """
    magnitude2 = u_d * u_d + u_q * u_q
    outside = magnitude2 > u_max * u_max
    if not any_true(outside):
        return u_d, u_q, outside, outside
    u_d_lim = clip_symmetric(u_d, u_max)
    u_q_max = (u_max * u_max - u_d_lim * u_d_lim) ** 0.5
    u_q_lim = clip_symmetric(u_q, u_q_max)
    return u_d_lim, u_q_lim, u_d_lim != u_d, u_q_lim != u_q


def any_true(flags: Any) -> bool:
    """Whether any flag is set: ``bool(flags)`` for a number, ``flags.any()`` for an array."""
    if isinstance(flags, (bool, int, float)):
        return bool(flags)
    return bool(flags.any())
