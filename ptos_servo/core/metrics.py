"""Step-response metrics of one point-to-point move, on plain arrays (simulation or bag).

Conventions: t [s] increasing, y [rad], v [rad/s], u [A]; a move goes from y0 to target
and starts at time ``start``; only samples with t >= start count. The move size is
|target - y0|; the band is ``band`` (default 2 %) of that size.

* settling time: the time after ``start`` from which |y - target| stays within the band
  until the end of the record. Between the last sample outside the band and the next one
  the band edge crossing is interpolated linearly. 0 if every sample is inside, NaN if the
  last sample is outside (not settled within the record).
* overshoot [%]: the largest excursion beyond the target in the direction of the move,
  relative to the move size, 0 if none.
* steady-state error [rad]: max |y - target| over the final ``tail`` seconds.
* rise time [s]: from the first crossing of 10 % to the first crossing of 90 % of the move.
* peak speed [rad/s]: max |v|; speed-limit excess [%]: max(0, peak/v_max - 1) * 100.
* saturated fraction: share of samples with |u| >= u_max (1 - 1e-9).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

#: Settling band: a move has settled once it stays within BAND x |step| of its target.
BAND = 0.02
#: Smallest set-point change that starts a move [rad] (about 1.6 encoder counts at 2500 lines x4).
MIN_STEP = 1e-3


def _window(t: np.ndarray, start: float, *arrays: np.ndarray) -> list[np.ndarray]:
    t = np.asarray(t, dtype=float)
    keep = t >= start
    return [t[keep]] + [np.asarray(a, dtype=float)[keep] for a in arrays]


def _move_size(target: float, y0: float) -> float:
    size = abs(target - y0)
    if size == 0.0:
        raise ValueError("the move has zero size (target == y0)")
    return size


def settling_time(
    t: np.ndarray, y: np.ndarray, target: float, y0: float, start: float = 0.0, band: float = BAND
) -> float:
    """Time after ``start`` [s] from which |y - target| <= band * |target - y0| holds."""
    t, y = _window(t, start, y)
    tol = band * _move_size(target, y0)
    err = np.abs(y - target)
    outside = np.flatnonzero(err > tol)
    if outside.size == 0:
        return 0.0
    k = int(outside[-1])
    if k == err.size - 1:
        return math.nan
    # linear interpolation of the crossing of the band edge between samples k and k + 1
    frac = (err[k] - tol) / (err[k] - err[k + 1])
    return float(t[k] + frac * (t[k + 1] - t[k]) - start)


def overshoot_percent(t: np.ndarray, y: np.ndarray, target: float, y0: float, start: float = 0.0) -> float:
    """Largest excursion past the target in the move's direction [% of the move size]."""
    _, y = _window(t, start, y)
    size = _move_size(target, y0)
    beyond = (y - target) * math.copysign(1.0, target - y0)
    return float(max(0.0, beyond.max(initial=0.0)) / size * 100.0)


def steady_state_error(
    t: np.ndarray, y: np.ndarray, target: float, tail: float = 0.05
) -> float:
    """max |y - target| over the last ``tail`` seconds of the record [rad]."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    return float(np.abs(y[t >= t[-1] - tail] - target).max())


def rise_time(
    t: np.ndarray, y: np.ndarray, target: float, y0: float, start: float = 0.0,
    low: float = 0.1, high: float = 0.9,
) -> float:
    """Time from the first 10 % to the first 90 % crossing of the move [s] (NaN if never)."""
    t, y = _window(t, start, y)
    progress = (y - y0) / (target - y0)
    crossings = []
    for level in (low, high):
        idx = np.flatnonzero(progress >= level)
        if idx.size == 0:
            return math.nan
        k = int(idx[0])
        if k == 0:
            crossings.append(float(t[0]))
        else:
            frac = (level - progress[k - 1]) / (progress[k] - progress[k - 1])
            crossings.append(float(t[k - 1] + frac * (t[k] - t[k - 1])))
    return crossings[1] - crossings[0]


def peak_speed(v: np.ndarray) -> float:
    """max |v| [rad/s]."""
    return float(np.max(np.abs(np.asarray(v, dtype=float))))


def speed_excess_percent(v: np.ndarray, v_max: float) -> float:
    """How far the peak speed exceeds v_max [% of v_max], 0 if it does not."""
    return max(0.0, peak_speed(v) / v_max - 1.0) * 100.0


def saturated_fraction(u: np.ndarray, u_max: float) -> float:
    """Share of samples at the actuator limit, |u| >= u_max (1 - 1e-9)."""
    u = np.abs(np.asarray(u, dtype=float))
    return float(np.mean(u >= u_max * (1.0 - 1e-9)))


@dataclass(frozen=True)
class MoveMetrics:
    """Metrics of one move (see the module docstring); None where an input was not given."""

    target: float
    y0: float
    settling_time: float
    overshoot_percent: float
    steady_state_error: float
    rise_time: float
    peak_speed: float | None = None
    speed_excess_percent: float | None = None
    saturated_fraction: float | None = None

    def as_dict(self) -> dict[str, float | None]:
        """Plain dict with NaN replaced by None (JSON-ready)."""
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in asdict(self).items()}


def move_metrics(
    t: np.ndarray,
    y: np.ndarray,
    target: float,
    *,
    start: float = 0.0,
    y0: float | None = None,
    v: np.ndarray | None = None,
    u: np.ndarray | None = None,
    u_max: float | None = None,
    v_max: float | None = None,
    band: float = BAND,
    tail: float = 0.05,
) -> MoveMetrics:
    """All metrics of the move to ``target`` starting at ``start`` [s].

    y0 defaults to the first position at or after ``start``. Speed metrics need v (and v_max
    for the excess, math.inf giving 0), the saturated fraction needs u and u_max.
    """
    tw, yw = _window(t, start, y)
    if y0 is None:
        y0 = float(yw[0])
    peak = None if v is None else peak_speed(_window(t, start, v)[1])
    excess = None
    if v is not None and v_max is not None:
        excess = 0.0 if math.isinf(v_max) else speed_excess_percent(_window(t, start, v)[1], v_max)
    sat = None
    if u is not None and u_max is not None:
        sat = saturated_fraction(_window(t, start, u)[1], u_max)
    return MoveMetrics(
        target=float(target),
        y0=float(y0),
        settling_time=settling_time(tw, yw, target, y0, start, band),
        overshoot_percent=overshoot_percent(tw, yw, target, y0, start),
        steady_state_error=steady_state_error(tw, yw, target, tail),
        rise_time=rise_time(tw, yw, target, y0, start),
        peak_speed=peak,
        speed_excess_percent=excess,
        saturated_fraction=sat,
    )
