"""Metrics on plain arrays, against hand-built signals with known answers."""

import math

import numpy as np
import pytest

from ptos_servo.core import metrics


def _first_order(tau=0.1, target=2.0, n=2001, t_end=1.0):
    t = np.linspace(0.0, t_end, n)
    return t, target * (1.0 - np.exp(-t / tau))


def test_settling_time_of_first_order_step():
    t, y = _first_order()
    # |y - 2| = 2 exp(-t / tau) <= 0.04  <=>  t >= tau ln 50
    assert metrics.settling_time(t, y, 2.0, 0.0) == pytest.approx(0.1 * math.log(50), abs=1e-5)


def test_settling_time_counts_late_excursions_and_start():
    t = np.arange(0.0, 1.0, 0.01)
    y = np.where(t >= 0.2, 1.0, 0.0)
    y[70] = 1.05  # leaves the band once at t = 0.7
    assert metrics.settling_time(t, y, 1.0, 0.0, start=0.1) == pytest.approx(0.7 + 0.6 * 0.01 - 0.1, abs=1e-9)
    y[-1] = 0.9
    assert math.isnan(metrics.settling_time(t, y, 1.0, 0.0))
    assert metrics.settling_time(t, np.ones_like(t), 1.0, 0.0) == 0.0
    with pytest.raises(ValueError):
        metrics.settling_time(t, y, 1.0, 1.0)


def test_overshoot_of_underdamped_second_order():
    zeta, wn = 0.5, 20.0
    t = np.linspace(0.0, 2.0, 20001)
    wd = wn * math.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))  # 16.3 %
    assert metrics.overshoot_percent(t, y, 1.0, 0.0) == pytest.approx(expected, rel=1e-4)
    # a downward move overshoots below the target
    assert metrics.overshoot_percent(t, 3 - 2 * y, 1.0, 3.0) == pytest.approx(expected, rel=1e-4)
    assert metrics.overshoot_percent(*_first_order(), 2.0, 0.0) == 0.0


def test_rise_time_of_first_order_step():
    t, y = _first_order()
    assert metrics.rise_time(t, y, 2.0, 0.0) == pytest.approx(0.1 * math.log(9), abs=1e-5)


def test_steady_state_error_and_speed_and_saturation():
    t = np.linspace(0.0, 1.0, 101)
    y = 1.0 + np.where(t > 0.9, 1e-3, 0.1)
    assert metrics.steady_state_error(t, y, 1.0, tail=0.05) == pytest.approx(1e-3)
    v = np.array([0.0, 50.0, -103.0, 99.0])
    assert metrics.peak_speed(v) == 103.0
    assert metrics.speed_excess_percent(v, 100.0) == pytest.approx(3.0)
    assert metrics.speed_excess_percent(v, 200.0) == 0.0
    assert metrics.saturated_fraction(np.array([1.5, -1.5, 0.3, 1.0]), 1.5) == 0.5


def test_move_metrics_bundle():
    t, y = _first_order()
    v = np.gradient(y, t)
    m = metrics.move_metrics(t, y, 2.0, v=v, u=np.zeros_like(t), u_max=1.5, v_max=math.inf)
    assert m.y0 == 0.0 and m.settling_time == pytest.approx(0.1 * math.log(50), abs=1e-5)
    assert m.speed_excess_percent == 0.0 and m.saturated_fraction == 0.0
    bare = metrics.move_metrics(t, y, 2.0)
    assert bare.peak_speed is None and bare.speed_excess_percent is None
    t2 = np.linspace(0, 1, 11)
    d = metrics.move_metrics(t2, np.full(11, 0.5), 1.0, y0=0.0).as_dict()
    assert d["settling_time"] is None and d["rise_time"] is None
