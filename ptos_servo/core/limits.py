"""Physical limits of a point-to-point move on the double integrator (1), |u| <= u_max.

All from rest, acceleration bound a = b u_max [rad/s^2], stroke theta > 0 [rad]:

* TOC formula of the paper (Table 2): 2 sqrt(theta / a), the bang-bang time to reach the
  target exactly (and stop there).
* Minimum time to enter and stay within the band theta +- delta, delta = band * theta: the
  axis must reach p = theta - delta with a speed v_f from which it can still stop inside
  the band, v_f^2 <= 2 a (2 delta), and (with a speed limit) |v| <= v_max. The fastest way is
  bang-coast-bang: accelerate at a to the peak speed v_p, coast at v_p if v_p = v_max, brake
  at a to v_f = min(sqrt(4 a delta), v_max) at p. With v_p = sqrt(a p + v_f^2 / 2):

    - 2 a p <= v_f^2 (never needs braking):  t = sqrt(2 p / a)
    - v_p <= v_max:                          t = (2 v_p - v_f) / a
      (without a speed limit: 2 sqrt((theta + delta)/a) - 2 sqrt(delta/a), the equations sheet)
    - otherwise:   t = (2 v_max - v_f)/a + (p - (2 v_max^2 - v_f^2) / (2 a)) / v_max

  Against an opposing load d_L [A] (0 <= d_L < u_max) the acceleration is a1 = b (u_max - d_L)
  and the braking a2 = b (u_max + d_L): v_f = min(sqrt(4 a2 delta), v_max), peak
  v_p^2 = (p + v_f^2 / (2 a2)) 2 a1 a2 / (a1 + a2), t = v_p / a1 + (v_p - v_f) / a2, with a
  coast at v_max when v_p > v_max; d_L = 0 (a1 = a2 = a) gives the three cases above.
"""

from __future__ import annotations

import math

from ptos_servo.errors import ParameterError
from ptos_servo.validation import check_range


def _acceleration(b: float, u_max: float) -> float:
    if not (b > 0.0 and u_max > 0.0 and math.isfinite(b * u_max)):
        raise ParameterError(f"b = {b!r}, u_max = {u_max!r}: both must be in (0, inf)")
    return b * u_max


def toc_time(theta: float, b: float, u_max: float) -> float:
    """The paper's TOC formula 2 sqrt(|theta| / (b u_max)) [s]."""
    return 2.0 * math.sqrt(abs(theta) / _acceleration(b, u_max))


def band_entry_time(
    theta: float, b: float, u_max: float, v_max: float = math.inf, band: float = 0.02,
    d_load: float = 0.0,
) -> float:
    """Minimum time [s] to enter and stay within +-band*|theta| of theta from rest, against an
    opposing load d_load [A] (0 <= d_load < u_max; the module docstring)."""
    a = _acceleration(b, u_max)
    check_range("v_max", v_max, 0.0, low_open=True, allow_inf=True)
    check_range("band", band, 0.0, 1.0, low_open=True, high_open=True)
    check_range("d_load", d_load, 0.0, u_max, high_open=True)
    a1, a2 = a - b * d_load, a + b * d_load
    theta = abs(theta)
    delta = band * theta
    p = theta - delta
    v_f = min(math.sqrt(4.0 * a2 * delta), v_max)
    if 2.0 * a1 * p <= v_f * v_f:
        return math.sqrt(2.0 * p / a1)
    v_p = math.sqrt((p + v_f * v_f / (2.0 * a2)) * 2.0 * a1 * a2 / (a1 + a2))
    if v_p <= v_max:
        return v_p / a1 + (v_p - v_f) / a2
    coast = p - v_max**2 / (2.0 * a1) - (v_max**2 - v_f**2) / (2.0 * a2)
    return v_max / a1 + (v_max - v_f) / a2 + coast / v_max
