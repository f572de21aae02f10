"""Average-value SVPWM inverter: the voltage-vector limit of the drive.

Over one PWM period the inverter applies, on average, the commanded dq voltage vector as
long as it lies inside the circle inscribed in the SVPWM hexagon, |u_dq| ≤ V_dc/√3 (linear
modulation, no over-modulation). A command outside is scaled back onto the circle
**preserving its direction** (the d/q ratio of the PID outputs is kept), as drives do that
limit the modulation index; switching ripple and dead time are not modelled.

The function works on floats (the single motor's hot path) and on numpy arrays (the
batch) alike: it uses arithmetic and comparisons only.
"""

from __future__ import annotations

from typing import Any, TypeVar

Num = TypeVar("Num")


def limit_voltage(u_d: Num, u_q: Num, u_max: float) -> tuple[Num, Num, Num]:
    """Return (u_d', u_q', saturated): the vector scaled by u_max / max(|u|, u_max) [V].

    ``saturated`` is True (element-wise for arrays) where the command exceeded ``u_max``.
    """
    magnitude2 = u_d * u_d + u_q * u_q
    saturated = magnitude2 > u_max * u_max
    if not any_true(saturated):
        return u_d, u_q, saturated
    magnitude = magnitude2**0.5
    # scale = u_max/|u| where saturated, exactly 1 elsewhere; written arithmetically so that
    # it also works element-wise on arrays (the +1 only keeps the unused branch finite)
    scale = 1 + saturated * (u_max / (magnitude + (1 - saturated)) - 1)
    return u_d * scale, u_q * scale, saturated


def any_true(flags: Any) -> bool:
    """Whether any flag is set: ``bool(flags)`` for a number, ``flags.any()`` for an array."""
    if isinstance(flags, (bool, int, float)):
        return bool(flags)
    return bool(flags.any())
