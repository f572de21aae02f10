"""The PTOS control core on the PMSM plant (no ROS): the paper's experiments (Section 5).

Fig. 9 (no load), Figs. 10–13 (load torques), Figs. 5, 11–12 (speed limits). The
controller samples the encoder at T = 2 ms; the drive's current loops run at 20 kHz
underneath (:class:`ptos_sim.pmsm.PmsmPlant` with the default, assumed R_s, L, V_dc).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ptos_servo.core.metrics import move_metrics
from ptos_servo.core.paper import FIG9_SETTLING, RATED_TORQUE, target_of
from ptos_servo.core.params import PtosParams
from ptos_servo.closedloop.simulate import Trace, simulate
from ptos_sim.params import MotorParams
from ptos_sim.pmsm import PmsmPlant

COUNT = 2 * math.pi / 10000  # one encoder count [rad]
PI = math.pi


def move(target: float, duration: float, load: float = 0.0, v_max: float = math.inf) -> Trace:
    plant = PmsmPlant(load=load)
    plant.reset()
    return simulate(PtosParams(v_max=v_max), plant, target, duration)


@pytest.mark.parametrize("multiple", sorted(FIG9_SETTLING))
def test_fig9_settling_times_and_overshoot_without_load(multiple: int) -> None:
    target, paper = target_of(multiple), FIG9_SETTLING[multiple]
    trace = move(target, 0.5)
    m = move_metrics(trace.t, trace.y, target, y0=0.0)
    assert m.settling_time == pytest.approx(paper, rel=0.10)
    assert m.overshoot_percent <= 2.0


def test_negative_move_mirrors_the_positive_one() -> None:
    up, down = move(2 * PI, 0.4), move(-2 * PI, 0.4)
    t_up = move_metrics(up.t, up.y, 2 * PI, y0=0.0).settling_time
    t_down = move_metrics(down.t, down.y, -2 * PI, y0=0.0).settling_time
    assert t_down == pytest.approx(t_up, abs=0.004)  # up to the encoder's floor asymmetry


@pytest.mark.parametrize(
    "target, load",
    [(2 * PI, 0.1), (2 * PI, 0.24), (2 * PI, RATED_TORQUE), (4 * PI, 0.1), (4 * PI, 0.24),
     (PI, 0.1)],
)
def test_load_torque_steady_state_error_within_one_count(target: float, load: float) -> None:
    """Figs. 10–13: T_L up to the rated 0.64 N·m (d = −0.9 A). The encoder reading settles
    within one count of the target (the true angle within quantisation plus one count),
    and the observer's d̂ converges on the true d = −T_L/k_t."""
    trace = move(target, 0.8, load)
    tail = trace.t >= trace.t[-1] - 0.1
    assert np.max(np.abs(trace.y_meas[tail] - target)) <= COUNT * (1 + 1e-9)
    assert np.max(np.abs(trace.y[tail] - target)) < 2 * COUNT
    m = move_metrics(trace.t, trace.y, target, y0=0.0)
    assert m.overshoot_percent <= 2.0
    assert trace.d[-1] == pytest.approx(-load / MotorParams().k_t, rel=1e-9)
    assert trace.d_hat[-1] == pytest.approx(trace.d[-1], rel=0.01)


@pytest.mark.parametrize(
    "v_max, target, load",
    [(100.0, 8 * PI, 0.0), (100.0, 16 * PI, 0.0), (150.0, 8 * PI, 0.0), (150.0, 16 * PI, 0.0),
     (100.0, 4 * PI, 0.1), (100.0, 4 * PI, 0.24)],
)
def test_speed_stays_within_two_percent_of_the_limit(v_max: float, target: float, load: float) -> None:
    trace = move(target, 0.8, load, v_max)
    speed = np.abs(trace.v)
    assert speed.max() <= 1.02 * v_max
    assert speed.max() >= 0.98 * v_max  # the limit is reached, not merely respected
    m = move_metrics(trace.t, trace.y, target, y0=0.0)
    assert m.overshoot_percent <= 2.0
    assert not math.isnan(m.settling_time)
