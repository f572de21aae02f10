"""A run split into point-to-point moves, each measured against the physical limit.

Only the samples of the loop count: those with a measured position y (a controller_state
published without an encoder sample, e.g. the NO_ENCODER fault before the first one, has y =
NaN; it is stamped when published, so in stamp order it can fall among samples taken earlier
but answered later, holding a target of another moment). A move starts at every such sample
where the set-point r changes by more than ``min_step`` [rad] from the current target (the
first finite set-point counts as a change), unless the axis is already within ``min_step`` of
the new target (e.g. the hold at the position after a fault reset); it ends at the next
change, at the drive's controlled stop (mode QUICK_STOP or DISABLED: the braking target of a
quick stop at shutdown or on cancel is the drive's, not a commanded move, and starts none), or
at the end of the record. Per move, on the samples of its window, with the core's metrics
(:mod:`ptos_servo.core.metrics`):

* settling time [s] into the ±band (2 %) of |target − y0|, staying there to the window's end
  (NaN if the window ends outside it), overshoot [% of the move], steady-state error [rad]
  (max |y − target| over the window's last ``tail`` seconds);
* peak speed [rad/s] (true speed when recorded, else v_hat) and its excess over v_max [%];
* saturation share: fraction of samples with |u| at u_max;
* limit [s]: minimum time to enter and stay within the band from rest with |u| ≤ u_max on the
  double integrator (1) with gain b (and |v| ≤ v_max), :func:`ptos_servo.core.limits.band_entry_time`;
  ratio = settling time / limit.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ptos_servo.analysis.run_data import RunData
from ptos_servo.core.limits import band_entry_time
from ptos_servo.core.metrics import BAND, MIN_STEP, move_metrics, peak_speed, speed_excess_percent
from ptos_servo.core.params import PtosParams
from ptos_servo.drive.state import MODE_DISABLED, MODE_QUICK_STOP
from ptos_servo.validation import check_range

#: Paper's rig (Section 5, the controller's defaults): i_q limit [A], plant gain b = k_t / J
#: [rad/(s^2 A)].
PAPER_U_MAX = PtosParams().u_max
PAPER_B = PtosParams().b
#: Length of the end of a move's window over which the steady-state error is taken [s].
TAIL = 0.05
#: Time tolerance of window edges [s]: the 1 ns resolution of bag stamps, so that a sample on
#: an edge counts alike whether the time base came from a bag or from memory.
TIME_EPS = 1e-9

#: Modes of the drive's controlled stop (ControllerState.mode): they end a move, start none.
STOP_MODES: tuple[int, ...] = (MODE_QUICK_STOP, MODE_DISABLED)

#: Keys of a move in ``--json`` output, in order (SI units, overshoot in %).
JSON_KEYS: tuple[str, ...] = ("start", "target", "settling_time", "overshoot",
                              "steady_state_error", "peak_speed", "limit", "ratio")


@dataclass(frozen=True)
class Segment:
    """Samples [k0, k1) of a run forming one move from y0 to target [rad]."""

    k0: int
    k1: int
    y0: float
    target: float


@dataclass(frozen=True)
class Move:
    """One move's metrics (see the module docstring); times relative to the run's t [s]."""

    start: float
    end: float
    y0: float
    target: float
    settling_time: float
    overshoot: float
    steady_state_error: float
    peak_speed: float
    speed_excess: float
    saturation: float
    limit: float
    ratio: float

    def as_dict(self) -> dict[str, float | None]:
        """JSON-ready: the :data:`JSON_KEYS` first, then the rest; NaN as None."""
        raw = asdict(self)
        ordered = {k: raw[k] for k in JSON_KEYS} | {k: v for k, v in raw.items() if k not in JSON_KEYS}
        return {k: finite_or_none(v) for k, v in ordered.items()}


def finite_or_none(value: Any) -> Any:
    """JSON-ready value: a NaN or infinite float (not settled, no limit) as None."""
    return None if isinstance(value, float) and not math.isfinite(value) else value


def split_moves(run: RunData, min_step: float = MIN_STEP) -> list[Segment]:
    """The moves of ``run`` at its set-point changes (module docstring); [] if there are none."""
    check_range("min_step", min_step, 0.0, low_open=True)
    # every set-point change and every controlled stop (target NaN) ends the move before
    changes: list[tuple[int, float]] = []
    target = math.nan
    stopping = np.isin(run.mode, STOP_MODES)
    for k in np.flatnonzero(np.isfinite(run.r) & measured(run)):
        if stopping[k]:
            if not (changes and math.isnan(changes[-1][1])):
                changes.append((int(k), math.nan))
            target = math.nan  # after the stop (and a reset), the next target is a change
            continue
        r = float(run.r[k])
        if math.isnan(target) or abs(r - target) > min_step:
            target = r
            changes.append((int(k), r))
    ends = [k for k, _ in changes[1:]] + [len(run)]
    return [Segment(k0, k1, float(run.y[k0]), r) for (k0, r), k1 in zip(changes, ends)
            if abs(r - float(run.y[k0])) > min_step]  # False for a stop's NaN


def measured(run: RunData) -> np.ndarray:
    """Per sample: whether it holds a measured position y (a sample of the loop)."""
    return np.isfinite(run.y)


def measure(run: RunData, segment: Segment, u_max: float, b: float, v_max: float,
            band: float = BAND, tail: float = TAIL) -> Move:
    """The metrics of one move of ``run`` (module docstring)."""
    k0, k1 = segment.k0, segment.k1
    keep = measured(run)[k0:k1]
    t = run.t[k0:k1][keep]
    start = float(t[0])
    end = float(run.t[k1]) if k1 < len(run) else float(run.t[-1])
    metrics = move_metrics(t, run.y[k0:k1][keep], segment.target, start=start, y0=segment.y0,
                           u=run.u[k0:k1][keep], u_max=u_max, band=band, tail=tail + TIME_EPS)
    ts, vs = run.speed
    window = (ts >= start - TIME_EPS) & ((ts < end - TIME_EPS) if k1 < len(run) else
                                         (ts <= end + TIME_EPS))
    v = vs[window]
    peak = peak_speed(v) if v.size else math.nan
    excess = 0.0 if (math.isinf(v_max) or not v.size) else speed_excess_percent(v, v_max)
    limit = band_entry_time(segment.target - segment.y0, b, u_max, v_max, band)
    assert metrics.saturated_fraction is not None  # u was given
    return Move(
        start=start, end=end, y0=segment.y0, target=segment.target,
        settling_time=metrics.settling_time, overshoot=metrics.overshoot_percent,
        steady_state_error=metrics.steady_state_error, peak_speed=peak, speed_excess=excess,
        saturation=float(metrics.saturated_fraction), limit=limit,
        ratio=metrics.settling_time / limit,
    )


def analyze(run: RunData, u_max: float = PAPER_U_MAX, b: float = PAPER_B,
            v_max: float = math.inf, *, band: float = BAND, min_step: float = MIN_STEP,
            tail: float = TAIL) -> list[Move]:
    """Every move of ``run`` with its metrics; [] for a run without set-point changes.

    Args:
        u_max: actuator limit [A] (saturation share and the limit).
        b: plant gain [rad/(s^2 A)] of the physical limit.
        v_max: speed limit [rad/s] of the limit and of the speed excess; inf: none.
    """
    u_max, b = (float(check_range(n, v, 0.0, low_open=True)) for n, v in (("u_max", u_max), ("b", b)))
    v_max = float(check_range("v_max", v_max, 0.0, low_open=True, allow_inf=True))
    return [measure(run, s, u_max, b, v_max, band, tail) for s in split_moves(run, min_step)]


def moves_json(moves: list[Move]) -> dict[str, Any]:
    """``{"moves": [move.as_dict(), ...]}``."""
    return {"moves": [m.as_dict() for m in moves]}
