"""The one range check of every parameter dataclass and function argument (pure).

Every check raises :class:`~ptos_servo.errors.ParameterError` with one message form:
``name = value: allowed range is [low, high]`` (brackets open where the bound is excluded),
so a user sees the parameter, what was given and what is allowed.
"""

from __future__ import annotations

import math
import numbers

from ptos_servo.errors import ParameterError


def check_range(
    name: str,
    value: float,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    high_open: bool = False,
    integer: bool = False,
    allow_inf: bool = False,
) -> float:
    """Return ``value`` if it is a number in the range, else raise ParameterError.

    Args:
        low, high: the bounds; ``low_open`` / ``high_open`` exclude them.
        integer: the value must be an int (bool is never a number here).
        allow_inf: +inf is allowed where ``high`` is inf (e.g. v_max = inf: no limit).
    """
    kinds = numbers.Integral if integer else numbers.Real  # numpy scalars too
    if isinstance(value, bool) or not isinstance(value, kinds):
        raise ParameterError(f"{name} = {value!r}: must be {'an integer' if integer else 'a number'}")
    finite = math.isfinite(value) or (allow_inf and value == math.inf == high)
    too_low = value <= low if low_open else value < low
    too_high = value >= high if high_open and value != math.inf else value > high
    if not finite or too_low or too_high:
        bracket_low = "(" if low_open else "["
        bracket_high = ")" if high_open or (high == math.inf and not allow_inf) else "]"
        raise ParameterError(f"{name} = {value!r}: allowed range is {bracket_low}{low}, {high}{bracket_high}")
    return value
