"""Every v_max > 0 respected (#11.7): peak speed <= 1.02 v_max for every move, v_max >= 1 rad/s.

The hand-over of the speed stage at e_h = min(e_m, e_v) (core/controller.py) and the
one-sample-ahead entry check; Table 2 stays as it was (test_core_table2.py).
"""

import math

import numpy as np
import pytest

from ptos_servo.core.controller import PtosController, handover_distance, ptos_velocity_profile
from ptos_servo.core.modes import Mode
from ptos_servo.core.limits import band_entry_time
from ptos_servo.core.metrics import move_metrics
from ptos_servo.core.params import PtosParams
from ptos_servo.closedloop.simulate import simulate
from ptos_sim.double_integrator import DoubleIntegrator

PI = math.pi
V_MAX = (1.0, 2.0, 5.0, 10.0, 20.0, 31.0, 50.0, 100.0, 150.0)
TARGETS = (PI, 2 * PI, 4 * PI, 8 * PI, 16 * PI)


def _duration(p: PtosParams, target: float) -> float:
    # the physical limit with the speed limit, plus the linear zone's settling and margin
    return 1.3 * band_entry_time(target, p.b, p.u_max, p.v_max) + 0.5


def _check(trace, p: PtosParams, target: float) -> None:
    m = move_metrics(trace.t, trace.y, target, y0=0.0, v=trace.v, u=trace.u, u_max=p.u_max, v_max=p.v_max)
    assert m.peak_speed <= 1.02 * p.v_max, (p.v_max, target, m.peak_speed)
    assert m.overshoot_percent <= 2.0, (p.v_max, target, m.overshoot_percent)
    assert not math.isnan(m.settling_time), (p.v_max, target)


def _short_targets(p: PtosParams) -> tuple[float, ...]:
    # strokes below r_hat_m = v_m^2/(b alpha u_max) never reach v_m
    return (0.3 * p.r_hat_m, 0.9 * p.r_hat_m)


@pytest.mark.parametrize("v_max", V_MAX)
def test_double_integrator_peak_within_2_percent(v_max):
    p = PtosParams(v_max=v_max)
    for target in TARGETS + _short_targets(p):
        for sign in (1.0, -1.0):
            plant = DoubleIntegrator(b=p.b, u_max=p.u_max)
            plant.reset()
            trace = simulate(p, plant, sign * target, _duration(p, target))
            _check(trace, p, sign * target)


@pytest.mark.parametrize("v_max", (2.0, 5.0, 20.0, 31.0, 50.0, 150.0))
def test_double_integrator_with_encoder_peak_within_2_percent(v_max):
    p = PtosParams(v_max=v_max)
    for target in (PI, 4 * PI):
        plant = DoubleIntegrator(b=p.b, u_max=p.u_max, counts_per_rev=10000)
        plant.reset()
        _check(simulate(p, plant, target, _duration(p, target)), p, target)


@pytest.mark.parametrize(
    "v_max, targets",
    [(5.0, (PI, 4 * PI)), (10.0, (PI,)), (20.0, (PI, 8 * PI)), (31.0, (4 * PI,)), (50.0, (4 * PI, 16 * PI)),
     (100.0, (16 * PI,)), (150.0, (16 * PI,))],
)
def test_pmsm_speed_stage_overshoot_is_bounded(v_max, targets):
    """On the PMSM the hand-over no longer re-accelerates (the issue's +335 % at v_m = 5),
    but the speed stage (21) itself overshoots v_m by 2-6 % (measured: 4.3 % at 5, 6.1 % at 10,
    5.1 % at 20, 4.8 % at 31, 3.8 % at 50, 1.8 % at 100 rad/s): the drive's current loop with
    Table 1's gains reaches 90 % of an i_q step only after 4 ms, a lag the double-integrator
    model of the controller and its observer do not know. The +2 % goal is met on the double
    integrator (tests above), not here; the bound below pins today's behaviour, and the peak
    is in the speed stage, never after the hand-over. This is the paper's model (tau_i = 0);
    the current-lag model tau_i and what it achieves: test_core_current_lag.py; with the
    current-deficit model kappa_i too the peak is within 2 %: test_core_current_deficit.py."""
    from ptos_sim.pmsm import PmsmPlant

    p = PtosParams(v_max=v_max)
    for target in targets:
        plant = PmsmPlant()
        plant.reset()
        trace = simulate(p, plant, target, _duration(p, target))
        m = move_metrics(trace.t, trace.y, target, y0=0.0, v=trace.v, u=trace.u, u_max=p.u_max, v_max=v_max)
        assert m.peak_speed <= 1.07 * v_max, (v_max, target, m.peak_speed)
        assert m.overshoot_percent <= 2.0 and not math.isnan(m.settling_time)
        handed_over = np.flatnonzero(np.diff((trace.mode == Mode.SPEED_REGULATION).astype(int)) == -1)
        after = trace.v[handed_over[-1] + 1:]
        assert after.max() <= 1.02 * v_max


def test_handover_distance_closed_form():
    for v_max in V_MAX:
        p = PtosParams(v_max=v_max)
        e_h = handover_distance(p)
        assert e_h <= p.e_m
        # the PTOS reference at the hand-over is at most v_m, and equals it unless e_h = e_m
        f = ptos_velocity_profile(e_h, p)
        assert f <= v_max * (1 + 1e-12)
        if e_h < p.e_m:
            assert f == pytest.approx(v_max, rel=1e-12)
        # e_v < e_m exactly when v_m < 1.5 J_p (the paper's (20) kept above)
        assert (e_h < p.e_m) == (v_max < 1.5 * p.J_p)
    assert handover_distance(PtosParams()) == math.inf


def test_v_max_5_no_longer_reaccelerates():
    # the case: `ptos offline step --target 60 --v-max 5 --duration 15` peaked at 21.7 rad/s
    p = PtosParams(v_max=5.0)
    plant = DoubleIntegrator(b=p.b, u_max=p.u_max)
    plant.reset()
    trace = simulate(p, plant, 60.0, 15.0)
    assert max(abs(trace.v)) <= 5.0 * 1.02
    modes = list(trace.mode)
    # speed regulation, then PTOS from the hand-over on: never back to speed regulation
    first_after = modes.index(Mode.SPEED_REGULATION) + modes[modes.index(Mode.SPEED_REGULATION):].index(Mode.HOLD)
    assert Mode.SPEED_REGULATION not in modes[first_after:]


def test_first_sample_from_rest_respects_a_small_v_max():
    # one sample at u_max from rest is b u_max T = 3.36 rad/s: the entry check must see it
    p = PtosParams(v_max=1.0)
    c = PtosController(p)
    c.reset(0.0)
    out = c.step(0.0, 10.0)
    assert out.mode == Mode.SPEED_REGULATION
    assert p.b * p.T * out.u_applied <= 1.0


@pytest.mark.parametrize("plant_kind, bound", [("double-integrator", 1.035), ("pmsm", 1.05)])
def test_v_max_1_with_the_rigs_encoder_is_limited_by_quantisation(plant_kind, bound):
    """At 1 rad/s the 10 000-count encoder moves 3.2 counts a sample: the observer's speed
    estimate carries +-1 count / T = 0.31 rad/s of quantisation noise, and the true speed
    ripples by a few percent around v_m (measured: +2.8 % peak on the double integrator,
    +4.3 % on the PMSM, with the paper's k_p and omega_o; mean on v_m). Not a hand-over fault:
    exact positions give <= 2 % (test above); lower k_p or omega_o reduce the ripple."""
    from ptos_sim.pmsm import PmsmPlant

    p = PtosParams(v_max=1.0)
    if plant_kind == "pmsm":
        plant = PmsmPlant()
    else:
        plant = DoubleIntegrator(b=p.b, u_max=p.u_max, counts_per_rev=10000)
    plant.reset()
    trace = simulate(p, plant, PI, _duration(p, PI))
    regulated = trace.v[trace.mode == Mode.SPEED_REGULATION][100:]
    assert abs(regulated.mean() - 1.0) <= 0.005
    assert max(abs(trace.v)) <= bound
    slower = PtosParams(v_max=1.0, k_p=0.05, omega_o=60.0)
    plant = DoubleIntegrator(b=p.b, u_max=p.u_max, counts_per_rev=10000)
    plant.reset()
    assert max(abs(simulate(slower, plant, PI, _duration(p, PI)).v)) <= 1.02
