"""Move splitting and per-move metrics on synthetic runs with closed-form answers."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import brentq

from ptos_servo.analysis.moves import JSON_KEYS, analyze, moves_json, split_moves
from ptos_servo.analysis.run_data import MotorData, RunData
from ptos_servo.errors import ParameterError

DT = 1e-4
ZETA, OMEGA_N = 0.5, 30.0
SIGMA = ZETA * OMEGA_N
OMEGA_D = OMEGA_N * math.sqrt(1.0 - ZETA**2)


def second_order_error(t: np.ndarray | float) -> np.ndarray | float:
    """1 − y(t) of the unit step response of s² + 2ζω_n s + ω_n²."""
    return np.exp(-SIGMA * t) * (np.cos(OMEGA_D * t) + ZETA / math.sqrt(1 - ZETA**2)
                                 * np.sin(OMEGA_D * t))


def second_order_settling(band: float = 0.02) -> float:
    """Closed-form 2 % settling: the extrema of 1 − y are at kπ/ω_d with |e| = exp(−σ kπ/ω_d);
    the band is left for good between the last extremum above it and the next zero of e."""
    k = math.floor(math.log(1.0 / band) / (SIGMA * math.pi / OMEGA_D))
    t_k = k * math.pi / OMEGA_D
    phi = math.atan(ZETA / math.sqrt(1 - ZETA**2))
    t_zero = (phi + math.pi / 2 + k * math.pi) / OMEGA_D
    sign = math.copysign(1.0, second_order_error(t_k))
    return brentq(lambda t: sign * second_order_error(t) - band, t_k, t_zero, xtol=1e-12)


def make_run(t: np.ndarray, r: np.ndarray, y: np.ndarray, v: np.ndarray | None = None,
             u: np.ndarray | None = None, motor: MotorData | None = None) -> RunData:
    zeros = np.zeros_like(t)
    return RunData(t=t, r=r, y=y, v_hat=zeros if v is None else v, d_hat=zeros,
                   u=zeros if u is None else u, mode=zeros, motor=motor)


def second_order_run(target: float = 2.0, duration: float = 1.0) -> RunData:
    t = np.arange(0.0, duration, DT)
    e = second_order_error(t)
    y = target * (1.0 - e)
    v = target * OMEGA_N / math.sqrt(1 - ZETA**2) * np.exp(-SIGMA * t) * np.sin(OMEGA_D * t)
    return make_run(t, np.full_like(t, target), y, v)


def first_order_square_wave(tau: float, levels: list[float], period: float) -> RunData:
    """Set-point stepping through ``levels`` every ``period`` s; y follows exactly with
    time constant tau from wherever it was at the step (starts at 0)."""
    t = np.arange(round(period * len(levels) / DT)) * DT
    r = np.array(levels)[np.minimum((t / period + 1e-9).astype(int), len(levels) - 1)]
    y = np.empty_like(t)
    y0, k0 = 0.0, 0
    for i, level in enumerate(levels):
        k1 = int(np.searchsorted(t, (i + 1) * period - 1e-9)) if i + 1 < len(levels) else t.size
        y[k0:k1] = level + (y0 - level) * np.exp(-(t[k0:k1] - t[k0]) / tau)
        y0, k0 = level + (y0 - level) * math.exp(-period / tau), k1
    return make_run(t, r, y)


def test_second_order_overshoot_settling_and_peak_speed_match_closed_forms() -> None:
    (move,) = analyze(second_order_run(), u_max=1.5, b=1120.0)
    assert move.start == 0.0 and move.y0 == 0.0 and move.target == 2.0
    expected_overshoot = 100.0 * math.exp(-ZETA * math.pi / math.sqrt(1 - ZETA**2))
    assert move.overshoot == pytest.approx(expected_overshoot, abs=1e-3)  # 16.303 %
    assert move.settling_time == pytest.approx(second_order_settling(), abs=2e-5)
    t_peak = math.atan(math.sqrt(1 - ZETA**2) / ZETA) / OMEGA_D
    v_peak = 2.0 * OMEGA_N / math.sqrt(1 - ZETA**2) * math.exp(-SIGMA * t_peak) * math.sin(
        OMEGA_D * t_peak)
    assert move.peak_speed == pytest.approx(v_peak, rel=1e-6)
    assert move.speed_excess == 0.0


def test_limit_and_ratio_use_the_band_entry_closed_form() -> None:
    target = 2 * math.pi
    run = second_order_run(target=target)
    (move,) = analyze(run, u_max=1.5, b=1120.0)
    a, delta = 1120.0 * 1.5, 0.02 * target
    limit = 2 * math.sqrt((target + delta) / a) - 2 * math.sqrt(delta / a)  # equations sheet
    assert move.limit == pytest.approx(limit, rel=1e-12)
    assert move.ratio == pytest.approx(move.settling_time / limit, rel=1e-12)


def test_square_wave_splits_into_one_move_per_step_with_first_order_settling() -> None:
    tau, period = 0.02, 0.4
    run = first_order_square_wave(tau, [1.0, -1.0, 2.0], period)
    moves = analyze(run)
    assert [m.target for m in moves] == [1.0, -1.0, 2.0]
    assert [m.start for m in moves] == pytest.approx([0.0, period, 2 * period], abs=DT)
    assert moves[1].y0 == pytest.approx(1.0 - math.exp(-period / tau), abs=1e-6)
    for m in moves:
        # |y − target| = |target − y0| exp(−t/τ): inside 2 % from τ ln 50 on, no overshoot
        assert m.settling_time == pytest.approx(tau * math.log(50.0), abs=1e-5)
        assert m.overshoot == 0.0
        # steady-state error: the largest |y − target| over the last 50 ms of the window
        last = period - DT - 0.05
        assert m.steady_state_error == pytest.approx(
            abs(m.target - m.y0) * math.exp(-last / tau), rel=6e-3)  # ±1 sample


def test_saturation_share_and_speed_excess() -> None:
    t = np.arange(0.0, 0.5, 0.002)
    y = 1.0 - np.exp(-t / 0.02)
    u = np.where(t < 0.15, 1.5, 0.4)  # 75 of 250 samples at the limit
    v = np.where(t < 0.1, 110.0, 0.0)
    (move,) = analyze(make_run(t, np.ones_like(t), y, v, u), u_max=1.5, v_max=100.0)
    assert move.saturation == pytest.approx(75 / 250, abs=1e-12)
    assert move.peak_speed == 110.0
    assert move.speed_excess == pytest.approx(10.0)


def test_true_speed_on_its_own_time_base_is_preferred_to_v_hat() -> None:
    t = np.arange(0.0, 0.5, 0.002)
    y = 1.0 - np.exp(-t / 0.02)
    tm = np.arange(0.0, 0.5, 0.0005)
    motor = MotorData(t=tm, speed=50.0 * np.sin(np.pi * tm / 0.5))
    (move,) = analyze(make_run(t, np.ones_like(t), y, v=np.full_like(t, 7.0), motor=motor))
    assert move.peak_speed == pytest.approx(50.0, rel=1e-5)


def test_no_set_point_change_gives_no_moves() -> None:
    t = np.arange(0.0, 0.2, 0.002)
    held = make_run(t, np.full_like(t, 3.0), np.full_like(t, 3.0))
    assert analyze(held) == []
    never = make_run(t, np.full_like(t, math.nan), np.zeros_like(t))
    assert split_moves(never) == []


def test_set_point_prefix_of_nan_and_a_change_to_the_current_position() -> None:
    t = np.arange(0.0, 0.6, 0.002)
    r = np.where(t < 0.1, math.nan, np.where(t < 0.4, 1.0, 0.0))
    y = np.where(t < 0.1, 0.0, 1.0 - np.exp(-np.maximum(t - 0.1, 0) / 0.01))
    y = np.where(t < 0.4, y, y[np.searchsorted(t, 0.4) - 1])  # axis stays: it is there already
    r[t >= 0.5] = y[-1]  # a set-point change to where the axis is: ends the move, no new one
    segments = split_moves(make_run(t, r, y))
    assert [(s.k0, s.target) for s in segments] == [(int(np.searchsorted(t, 0.1)), 1.0),
                                                   (int(np.searchsorted(t, 0.4)), 0.0)]
    assert segments[1].k1 == int(np.searchsorted(t, 0.5))


def test_states_without_a_position_start_and_split_no_move() -> None:
    """A set-point taken before the first encoder sample (controller_state of the NO_ENCODER
    fault: y = NaN, stamped when published) starts the move at the first sample; such states
    falling among the samples in stamp order, with the target of their own moment, neither
    split the move nor enter its metrics."""
    tau = 0.02
    t = np.arange(0.0, 0.5, 0.002)
    start = int(np.searchsorted(t, 0.1))
    y = np.where(t < t[start], math.nan, 1.0 - np.exp(-np.maximum(t - t[start], 0.0) / tau))
    r = np.ones_like(t)
    late = [start + 2, start + 5, start + 9]  # published later, stamped before these samples
    y[late], r[late] = math.nan, 0.0
    run = make_run(t, r, y)
    (segment,) = split_moves(run)
    assert (segment.k0, segment.k1, segment.y0, segment.target) == (start, t.size, 0.0, 1.0)
    (move,) = analyze(run)
    assert move.start == t[start]
    assert move.settling_time == pytest.approx(tau * math.log(50.0), abs=2e-3)  # ±1 sample
    assert move.overshoot == 0.0


def test_a_controlled_stop_ends_the_move_and_starts_none() -> None:
    """Quick stop (mode 5: braking to the drive's stopping point) and DISABLED (6) end the
    move they interrupt, at the stop's first sample; after a reset (holding where the axis
    is: no move) the next set-point is a move again."""
    from ptos_servo.drive.state import MODE_DISABLED, MODE_HOLD, MODE_QUICK_STOP

    t = np.arange(0.0, 1.0, 0.002)
    edges = [int(np.searchsorted(t, x)) for x in (0.3, 0.4, 0.5, 0.6)]
    y = np.where(t < 0.3, 3.0 * t, 0.9)  # still moving to 2.0 at the stop
    r = np.full_like(t, 2.0)
    mode = np.full_like(t, float(MODE_HOLD))
    r[edges[0]:edges[1]], mode[edges[0]:edges[1]] = 0.95, MODE_QUICK_STOP
    mode[edges[1]:edges[2]] = MODE_DISABLED
    r[edges[2]:edges[3]] = 0.9  # reset: holding at y
    r[edges[3]:] = 0.0
    y[edges[3]:] = 0.9 * np.exp(-(t[edges[3]:] - t[edges[3]]) / 0.02)
    zeros = np.zeros_like(t)
    run = RunData(t=t, r=r, y=y, v_hat=zeros, d_hat=zeros, u=zeros, mode=mode)
    segments = split_moves(run)
    assert [(s.k0, s.k1, s.target) for s in segments] == [(0, edges[0], 2.0),
                                                           (edges[3], t.size, 0.0)]
    first, second = analyze(run)
    assert first.end == t[edges[0]] and math.isnan(first.settling_time)  # interrupted
    assert second.y0 == 0.9 and second.settling_time == pytest.approx(0.02 * math.log(50.0),
                                                                       abs=2e-3)


def test_json_has_the_agreed_keys_in_si_and_null_for_unsettled() -> None:
    t = np.arange(0.0, 0.05, 0.002)  # too short to settle
    run = make_run(t, np.ones_like(t), 1.0 - np.exp(-t / 0.05))
    doc = json.loads(json.dumps(moves_json(analyze(run)), allow_nan=False))
    (move,) = doc["moves"]
    assert list(move)[: len(JSON_KEYS)] == list(JSON_KEYS)
    assert move["settling_time"] is None and move["ratio"] is None
    assert move["target"] == 1.0 and move["start"] == 0.0
    assert move["limit"] == pytest.approx(2 * math.sqrt(1.02 / 1680) - 2 * math.sqrt(0.02 / 1680))


@pytest.mark.parametrize("kwargs, name", [({"u_max": 0.0}, "u_max"), ({"b": math.nan}, "b"),
                                          ({"v_max": -1.0}, "v_max"), ({"min_step": 0.0}, "min_step")])
def test_invalid_parameters_are_rejected_by_name(kwargs: dict, name: str) -> None:
    with pytest.raises(ParameterError, match=name):
        analyze(second_order_run(duration=0.1), **kwargs)


def test_run_data_validates_its_arrays() -> None:
    t = np.arange(5.0)
    with pytest.raises(ParameterError, match="samples"):
        make_run(t, np.zeros(4), np.zeros(5))
    with pytest.raises(ParameterError, match="non-decreasing"):
        make_run(t[::-1].copy(), np.zeros(5), np.zeros(5))


def test_from_trace_uses_the_encoder_reading_and_the_true_speed() -> None:
    t = np.arange(0.0, 0.4, 0.002)
    y = 1.0 - np.exp(-t / 0.02)
    trace = SimpleNamespace(t=t, r=np.ones_like(t), y=y + 1.0, y_meas=y, v=np.exp(-t),
                            v_hat=np.zeros_like(t), d=np.zeros_like(t), d_hat=np.full_like(t, 0.2),
                            u=np.zeros_like(t), u_unsat=np.zeros_like(t), mode=np.ones_like(t))
    run = RunData.from_trace(trace, label="x")
    assert run.label == "x" and np.array_equal(run.y, y) and np.array_equal(run.d_hat, trace.d_hat)
    assert analyze(run)[0].peak_speed == 1.0


def test_offline_core_run_reproduces_table2() -> None:
    """The offline core's moves (v_m = ∞ and 100 rad/s) against Table 2, ±3 ms."""
    from ptos_servo.core.paper import TABLE2_PTOS, TABLE2_PTOS_VM100, TABLE2_V_MAX
    from ptos_servo.core.params import PtosParams
    from ptos_servo.closedloop.simulate import simulate
    from ptos_sim.double_integrator import DoubleIntegrator

    cases = [(2, math.inf, TABLE2_PTOS), (4, math.inf, TABLE2_PTOS),
             (4, TABLE2_V_MAX, TABLE2_PTOS_VM100), (8, TABLE2_V_MAX, TABLE2_PTOS_VM100)]
    for multiple, v_max, table in cases:
        trace = simulate(PtosParams(v_max=v_max), DoubleIntegrator(), multiple * math.pi, 0.8)
        for position in ("y_meas", "y"):
            (move,) = analyze(RunData.from_trace(trace, position=position), v_max=v_max)
            assert move.settling_time == pytest.approx(table[multiple], abs=3e-3), (multiple, v_max)
            assert move.overshoot <= 2.0 and 1.0 < move.ratio < 1.5
            assert move.peak_speed <= v_max * 1.02
