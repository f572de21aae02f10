"""Physical limits: closed forms against a brute-force search over bang-coast-bang profiles."""

import math

import numpy as np
import pytest

from ptos_servo.core.limits import band_entry_time, toc_time
from ptos_servo.errors import ParameterError

A = 1120.0 * 1.5


def _brute_force(theta, v_max, band=0.02, n=400):
    """Min over profiles (accelerate at A to v_p, coast, brake at A to rest at X in the band)
    of the time after which the trajectory stays in the band, sampled on a fine time grid."""
    delta = band * theta
    best = math.inf
    v_cap = min(v_max, math.sqrt(A * (theta + delta)))
    for v_p in np.linspace(v_cap / n, v_cap, n):
        accel_dist = v_p**2 / A  # accelerate + brake
        for stop in np.linspace(theta - delta, theta + delta, 83)[1:-1]:
            coast = stop - accel_dist
            if coast < 0:
                continue
            t1 = v_p / A
            t2 = t1 + coast / v_p
            t_end = t2 + t1
            t = np.linspace(0.0, t_end, 4001)
            y = np.where(
                t < t1, 0.5 * A * t**2,
                np.where(t < t2, 0.5 * A * t1**2 + v_p * (t - t1),
                         stop - 0.5 * A * np.clip(t_end - t, 0, None) ** 2),
            )
            err = np.abs(y - theta) - delta
            outside = np.flatnonzero(err > 0)
            if outside.size == 0:
                entry = 0.0
            else:  # linear interpolation of the last entry into the band
                k = outside[-1]
                entry = t[k] + err[k] / (err[k] - err[k + 1]) * (t[k + 1] - t[k])
            best = min(best, entry)
    return best


def test_toc_formula():
    assert toc_time(2 * math.pi, 1120.0, 1.5) == pytest.approx(0.1223, abs=1e-4)
    assert toc_time(-4 * math.pi, 1120.0, 1.5) == pytest.approx(2 * math.sqrt(4 * math.pi / A))


def test_band_limit_closed_form_without_speed_limit():
    theta = 4 * math.pi
    delta = 0.02 * theta
    expected = 2 * math.sqrt((theta + delta) / A) - 2 * math.sqrt(delta / A)
    assert band_entry_time(theta, 1120.0, 1.5) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(
    "theta, v_max",
    [(2 * math.pi, math.inf), (16 * math.pi, math.inf), (16 * math.pi, 100.0),
     (8 * math.pi, 150.0), (4 * math.pi, 100.0), (50.0, 20.0)],
)
def test_band_limit_matches_brute_force(theta, v_max):
    closed = band_entry_time(theta, 1120.0, 1.5, v_max)
    brute = _brute_force(theta, v_max, n=120)
    # the search is a grid: it can only be slower, by at most its resolution
    assert brute >= closed - 1e-4
    assert brute == pytest.approx(closed, rel=3e-3)


def test_speed_limit_only_slows_and_invalid_input():
    assert band_entry_time(16 * math.pi, 1120.0, 1.5, 100.0) > band_entry_time(16 * math.pi, 1120.0, 1.5)
    assert band_entry_time(math.pi, 1120.0, 1.5, 1e6) == band_entry_time(math.pi, 1120.0, 1.5)
    with pytest.raises(ParameterError):
        band_entry_time(1.0, 1120.0, 1.5, 0.0)
    with pytest.raises(ParameterError):
        toc_time(1.0, -1.0, 1.5)
    for d_load in (-0.1, 1.5):  # an aiding load, or one the drive cannot overcome
        with pytest.raises(ParameterError, match="d_load"):
            band_entry_time(1.0, 1120.0, 1.5, d_load=d_load)
    # the loaded closed form at d_load -> 0 is the unloaded one
    assert band_entry_time(math.pi, 1120.0, 1.5, d_load=1e-12) == pytest.approx(
        band_entry_time(math.pi, 1120.0, 1.5), rel=1e-9)
