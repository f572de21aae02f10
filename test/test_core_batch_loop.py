"""The closed-loop batch simulator equals the scalar simulation, scenario by scenario (#13.3)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from ptos_servo.closedloop.batch_loop import Scenario, simulate_batch
from ptos_servo.core.metrics import move_metrics
from ptos_servo.core.params import PtosParams
from ptos_servo.closedloop.simulate import simulate
from ptos_servo.errors import ParameterError
from ptos_sim.double_integrator import DoubleIntegrator

PI = math.pi


class DelayedPlant:
    """A plant whose input acts ``delay`` s after the sample (the scalar reference)."""

    def __init__(self, plant, delay):
        self.plant, self.delay, self.u_old = plant, delay, 0.0

    def __getattr__(self, name):
        return getattr(self.plant, name)

    def advance(self, iq_ref, duration):
        if self.delay > 0.0:
            self.plant.advance(self.u_old, self.delay)
        self.plant.advance(iq_ref, duration - self.delay)
        self.u_old = iq_ref


def _di_scenarios():
    out = []
    for m in (1, 2, -4, 16):
        for v_max in (math.inf, 5.0, 100.0):
            out.append(Scenario(target=m * PI, params=PtosParams(v_max=v_max)))
    out.append(Scenario(target=2 * PI, b_plant=840.0, load=0.4, counts_per_rev=10000))
    out.append(Scenario(target=PI, params=PtosParams(zeta=0.9, y_l=0.6, alpha=0.8, omega_o=150.0, k_p=0.2, v_max=31.0),
                        b_plant=1400.0, load=-0.3, input_delay=0.0007))
    out.append(Scenario(target=4 * PI, params=PtosParams(observer="paper"), input_delay=0.001))
    return out


def _scalar_di(s, duration):
    plant = DoubleIntegrator(b=s.plant_b, disturbance=s.load,
                             counts_per_rev=s.counts_per_rev if s.counts_per_rev > 0 else None)
    plant.reset()
    return simulate(s.params, DelayedPlant(plant, s.input_delay), s.target, duration)


def test_double_integrator_equals_the_scalar_simulation_to_1e9():
    scenarios = _di_scenarios()
    result = simulate_batch(scenarios, 1.0)
    for j, s in enumerate(scenarios):
        trace = _scalar_di(s, 1.0)
        for name in ("y", "y_meas", "v", "u", "v_hat", "d_hat"):
            np.testing.assert_allclose(getattr(result, name)[j], getattr(trace, name), rtol=0, atol=1e-9)
        assert (result.mode[j] == trace.mode).all()
        m = move_metrics(trace.t, trace.y, s.target, y0=0.0, v=trace.v, v_max=s.params.v_max)
        bm = result.metrics
        assert bm.settling_time[j] == pytest.approx(m.settling_time, abs=1e-12, nan_ok=True)
        assert bm.overshoot_percent[j] == pytest.approx(m.overshoot_percent, abs=1e-9)
        assert bm.peak_speed[j] == pytest.approx(m.peak_speed, abs=1e-9)
        assert bm.speed_excess_percent[j] == pytest.approx(m.speed_excess_percent, abs=1e-9)
        assert bm.steady_state_error[j] == pytest.approx(m.steady_state_error, abs=1e-12)


def test_metrics_only_run_gives_the_same_metrics():
    scenarios = _di_scenarios()
    a = simulate_batch(scenarios, 0.6)
    b = simulate_batch(scenarios, 0.6, record=False, threads=1)
    assert b.y is None
    for name in ("settling_time", "overshoot_percent", "peak_speed", "steady_state_error"):
        np.testing.assert_array_equal(getattr(a.metrics, name), getattr(b.metrics, name))


def test_pmsm_equals_the_scalar_simulation_settling_to_one_sample():
    from ptos_sim.params import PmsmConfig
    from ptos_sim.pmsm import PmsmPlant

    scenarios = [
        Scenario(target=PI),
        Scenario(target=2 * PI, params=PtosParams(v_max=20.0)),
        Scenario(target=-4 * PI, b_plant=900.0, load=-0.2),
        Scenario(target=2 * PI, input_delay=0.0007, counts_per_rev=2500),
    ]
    duration = 0.45
    result = simulate_batch(scenarios, duration, "pmsm")
    T = PtosParams().T
    for j, s in enumerate(scenarios):
        config = PmsmConfig()
        config = replace(config, motor=replace(config.motor, b=s.plant_b), load_torque=s.load,
                         encoder=replace(config.encoder, counts_per_rev=s.counts_per_rev
                                         if s.counts_per_rev > 0 else config.encoder.counts_per_rev))
        plant = PmsmPlant(config)
        plant.reset()
        trace = simulate(s.params, DelayedPlant(plant, s.input_delay), s.target, duration)
        m = move_metrics(trace.t, trace.y, s.target, y0=0.0, v=trace.v)
        assert abs(result.metrics.settling_time[j] - m.settling_time) <= T, (j, m.settling_time)
        np.testing.assert_allclose(result.y[j], trace.y, rtol=0, atol=1e-6)


def test_noise_is_seeded_per_scenario():
    s = Scenario(target=PI, noise_std=2e-4, seed=3, counts_per_rev=10000)
    a = simulate_batch([s, s.with_(seed=4)], 0.3)
    b = simulate_batch([s], 0.3)
    np.testing.assert_array_equal(a.y[0], b.y[0])
    assert not np.array_equal(a.y[0], a.y[1])


def test_invalid_batches_are_refused():
    with pytest.raises(ParameterError):
        Scenario(target=PI, input_delay=0.002)
    with pytest.raises(ParameterError):
        Scenario(target=0.0)
    with pytest.raises(ParameterError):
        simulate_batch([Scenario(), Scenario(params=PtosParams(T=0.001))], 0.1)
    with pytest.raises(ParameterError):
        simulate_batch([Scenario()], 0.1, "stepper")


def test_each_scenario_gets_the_coefficients_of_its_own_parameters():
    """The tables derive each distinct parameter set once (shared objects matched by
    identity, equal ones by value) and give every scenario the row of its own."""
    from ptos_servo.closedloop.batch_loop import _controller_row, _controller_table, _di_table

    shared, other = PtosParams(), PtosParams(zeta=0.9, v_max=31.0)
    scenarios = [Scenario(params=shared), Scenario(params=other), Scenario(params=PtosParams()),
                 Scenario(params=shared, counts_per_rev=10000, b_plant=840.0, input_delay=0.001),
                 Scenario(params=replace(other))]
    ctrl, obs = _controller_table(scenarios)
    for j, s in enumerate(scenarios):
        c, o = _controller_row(s.params)
        np.testing.assert_array_equal(ctrl[j], c)
        np.testing.assert_array_equal(obs[j], o)
    assert not np.array_equal(ctrl[0], ctrl[1])
    np.testing.assert_array_equal(_di_table(scenarios)[:, 2], [0.0, 0.0, 0.0, 2 * PI / 10000, 0.0])
    np.testing.assert_array_equal(_di_table(scenarios)[3], [840.0, 0.0, 2 * PI / 10000, 0.001])
