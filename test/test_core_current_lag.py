"""The current-loop lag model tau_i of the controller (#11.7, the PMSM part).

core/controller.py: the observer gets the lag's known motion, the speed stage (21) runs on
z = v + b tau_i (i + d), which obeys the double integrator exactly. Checked on a plant that is
exactly a first-order current lag (closed forms), on the simulated PMSM with and without the
back-EMF decoupling of its current loop, and the batch kernels against the scalar code.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from ptos_servo.closedloop.batch_loop import Scenario, simulate_batch
from ptos_servo.core.controller import PtosController
from ptos_servo.core.modes import Mode
from ptos_servo.core.limits import band_entry_time
from ptos_servo.core.params import PtosParams
from ptos_servo.closedloop.simulate import simulate
from ptos_servo.paramfile import node_section
from ptos_sim.double_integrator import DoubleIntegrator
from ptos_sim.params import PmsmConfig
from ptos_sim.pmsm import PmsmPlant

PI = math.pi
PMSM_YAML = Path(__file__).resolve().parent.parent / "config" / "ptos_pmsm_drive.yaml"
#: the controller facing the simulated paper's drive (config/ptos_pmsm_drive.yaml)
TAU_I = PtosParams.from_mapping(node_section(PMSM_YAML, "controller")).tau_i
V_MAX = (2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
TARGETS = (PI, 4 * PI, 16 * PI)


class LaggedDoubleIntegrator:
    """y' = v, v' = b (i + d), i' = (u - i)/tau: exact over any interval with u held."""

    def __init__(self, b: float, tau: float, d: float = 0.0) -> None:
        self.b, self.tau, self.d = b, tau, d
        self.reset()

    def reset(self) -> None:
        self.time = self.position = self.speed = self.current = 0.0

    @property
    def disturbance(self) -> float:
        return self.d

    def encoder_position(self) -> float:
        return self.position

    def advance(self, u: float, h: float) -> None:
        b, tau, q = self.b, self.tau, self.current - u
        a = math.exp(-h / tau)
        self.position += (self.speed * h + b * (u + self.d) * h * h / 2 + b * q * tau * (h - tau * (1 - a)))
        self.speed += b * (u + self.d) * h + b * q * tau * (1 - a)
        self.current = u + q * a
        self.time += h


def _duration(p: PtosParams, target: float) -> float:
    return 1.3 * band_entry_time(target, p.b, p.u_max, p.v_max) + 0.5


def test_tau_i_is_the_area_of_the_drives_locked_rotor_step_response():
    """tau_i = int (1 - i_q(t)/i_q(inf)) dt of an i_q* step with the rotor locked (trapezoids
    over the 20 kHz ticks): the first-order time constant with the same speed still to come."""
    plant = PmsmPlant(speed_held=True)
    plant.reset()
    h = plant.config.current_loop.period
    i_q = [0.0]
    for _ in range(4000):  # 0.2 s, 30 times the slowest closed-loop mode
        plant.advance(1.0, h)
        i_q.append(plant.state()["iq"])
    i_q = np.array(i_q)
    assert i_q[-1] == pytest.approx(1.0, abs=1e-6)
    deficit = 1.0 - i_q / i_q[-1]
    area = h * (deficit[:-1] + deficit[1:]).sum() / 2
    assert area == pytest.approx(TAU_I, rel=0.02)
    assert TAU_I > 0.0 and PtosParams().tau_i == 0.0  # the paper's model stays the default


def test_observer_is_exact_on_a_first_order_lag_plant():
    """Constant d on a plant that is exactly the lag model: after the observer's transient
    (poles at 110 rad/s) v_hat and d_hat are exact during the move; the paper's model is not."""
    errors = {}
    for tau_i in (0.0, TAU_I):
        p = PtosParams(v_max=100.0, tau_i=tau_i)
        trace = simulate(p, LaggedDoubleIntegrator(p.b, TAU_I, d=0.3), 16 * PI, 0.5)
        late = trace.t >= 0.3
        errors[tau_i] = (np.abs(trace.v_hat - trace.v)[late].max(), np.abs(trace.d_hat - 0.3)[late].max())
    assert max(errors[TAU_I]) < 1e-6, errors
    assert min(errors[0.0]) > 1e-3, errors


def test_the_lag_term_is_the_observers_own():
    """The observer itself (no controller) is exact on the lag plant when given the lag's
    known input q = i - u of each sample: G_q = [E_v - L_v E_y, -L_d E_y] with its own gain
    L = H; without a lag G_q = 0 and q is ignored."""
    from ptos_servo.core.observer import ExtendedStateObserver, current_lag

    p = PtosParams(tau_i=TAU_I)
    obs = ExtendedStateObserver(p)
    lag = current_lag(p.b, p.T, p.tau_i)
    _, _, h = obs.matrices
    assert np.array_equal(obs.lag_gain, [lag.e_v - h[0] * lag.e_y, -h[1] * lag.e_y])
    assert lag.a == pytest.approx(math.exp(-p.T / TAU_I), rel=1e-15)
    plant = LaggedDoubleIntegrator(p.b, TAU_I, d=0.3)
    rng = np.random.default_rng(3)
    u = 0.0
    for _ in range(400):  # a random command held each sample; q is the plant's own
        q = plant.current - u
        plant.advance(u, p.T)
        v_hat, d_hat = obs.update(plant.position, u, q)
        u = float(rng.uniform(-1.0, 1.0))
    assert (v_hat, d_hat) == (pytest.approx(plant.speed, abs=1e-9), pytest.approx(0.3, abs=1e-9))
    plain = ExtendedStateObserver(PtosParams())
    assert np.array_equal(plain.lag_gain, [0.0, 0.0])
    assert plain.update(0.1, 0.5, 7.0) == ExtendedStateObserver(PtosParams()).update(0.1, 0.5)


@pytest.mark.parametrize("v_max", (1.0,) + V_MAX + (150.0,))
def test_speed_stage_on_a_first_order_lag_plant_respects_v_max(v_max):
    """The lag model makes (21) exact on z: peak <= 1.02 v_max; without it the same plant
    overshoots (the lag carries the speed past v_max)."""
    peaks = {}
    for tau_i in (0.0, TAU_I):
        p = PtosParams(v_max=v_max, tau_i=tau_i)
        worst = 0.0
        for target in TARGETS:
            plant = LaggedDoubleIntegrator(p.b, TAU_I)
            trace = simulate(p, plant, target, min(_duration(p, target), 3.0))
            worst = max(worst, float(np.abs(trace.v).max()))
        peaks[tau_i] = worst / v_max
    assert peaks[TAU_I] <= 1.02, peaks
    if v_max <= 50.0:
        assert peaks[0.0] > 1.02, peaks  # the case the model is for


def _pmsm_runs(v_max: float, config: PmsmConfig | None = None, tau_i: float = TAU_I):
    p = PtosParams(v_max=v_max, tau_i=tau_i)
    scenarios = [Scenario(target=t, params=p) for t in TARGETS]
    return simulate_batch(scenarios, _duration(p, TARGETS[-1]), "pmsm", pmsm_config=config)


DECOUPLED = dataclasses.replace(
    PmsmConfig(), current_loop=dataclasses.replace(PmsmConfig().current_loop, decoupling=True))


@pytest.mark.parametrize("v_max", V_MAX)
def test_pmsm_with_back_emf_decoupling_respects_v_max(v_max):
    """A current loop with the back-EMF feed-forward is a lag (gain 1): with tau_i the peak
    is <= 1.02 v_max (measured <= 1.5 %), without it up to +9.1 % (at 10 rad/s)."""
    result = _pmsm_runs(v_max, DECOUPLED)
    assert np.all(result.metrics.peak_speed <= 1.02 * v_max), result.metrics.peak_speed
    assert np.all(result.metrics.overshoot_percent <= 2.0)


#: measured peak excess [%] on the paper's drive (decoupling off) without / with tau_i
PAPER_DRIVE_EXCESS = {2.0: (3.1, 3.6), 5.0: (4.3, 3.7), 10.0: (6.1, 3.8), 20.0: (5.1, 3.9),
                      50.0: (3.8, 3.5), 100.0: (1.8, 1.7)}


@pytest.mark.parametrize("v_max", V_MAX)
def test_pmsm_paper_drive_peak_and_no_reacceleration(v_max):
    """The paper's drive has no back-EMF decoupling: its PI current loop lags i_q by
    p psi a / K_i during an acceleration a (a gain b_eff = b K_i/(K_i + p psi b) = 0.877 b,
    K_i = k_i f_s), a plant-gain error, not a lag. The peak stays up to 4 % over v_max (the
    same as a double integrator with b = 0.877 b gives); pinned here with 0.3 % margin. The
    speed never rises after the hand-over to PTOS. The speed stage's model of that deficit,
    kappa_i, brings it within 2 %: test_core_current_deficit.py."""
    result = _pmsm_runs(v_max)
    bound = 1.0 + (PAPER_DRIVE_EXCESS[v_max][1] + 0.3) / 100.0
    assert np.all(result.metrics.peak_speed <= bound * v_max), result.metrics.peak_speed
    assert np.all(result.metrics.overshoot_percent <= 2.0)
    assert not np.any(np.isnan(result.metrics.settling_time))
    for j in range(len(TARGETS)):
        regulating = np.flatnonzero(result.mode[j] == Mode.SPEED_REGULATION)
        if regulating.size:  # a stroke shorter than r_hat_m never regulates
            assert result.v[j, regulating[-1] + 1:].max() <= 1.02 * v_max


def test_pmsm_settling_without_speed_limit_not_degraded():
    # Fig. 9 targets, v_max = inf: 0.103 / 0.133 / 0.178 s with tau_i = 0
    scenarios = [Scenario(target=t, params=PtosParams(tau_i=tau)) for tau in (0.0, TAU_I)
                 for t in (PI, 2 * PI, 4 * PI)]
    m = simulate_batch(scenarios, 0.6, "pmsm", record=False).metrics
    before, after = m.settling_time[:3], m.settling_time[3:]
    np.testing.assert_allclose(before, (0.103, 0.133, 0.178), atol=1e-3)
    assert np.all(after <= 1.02 * before), (before, after)
    assert np.all(m.overshoot_percent <= 2.0)


#: the speed stage's current-deficit model of the paper's drive (test_core_current_deficit.py)
KAPPA_I = PtosParams.from_mapping(node_section(PMSM_YAML, "controller")).kappa_i


@pytest.mark.parametrize("field", ("tau_i", "kappa_i"))
def test_table2_double_integrator_unchanged_with_tau_i_zero(field):
    # the paper's model: bit-identical to a controller built without the field
    for v_max in (math.inf, 100.0):
        runs = []
        for p in (PtosParams(v_max=v_max), PtosParams(v_max=v_max, **{field: 0.0})):
            plant = DoubleIntegrator(b=p.b, u_max=p.u_max)
            plant.reset()
            runs.append(simulate(p, plant, 16 * PI, 0.6))
        assert np.array_equal(runs[0].u, runs[1].u)


@pytest.mark.parametrize("kappa_i", (0.0, KAPPA_I))
def test_batch_kernels_equal_the_scalar_controller_with_tau_i(kappa_i):
    """Also with the speed stage's deficit model kappa_i, with and without tau_i."""
    cases = ((2, math.inf, TAU_I, 0.0), (-4, 20.0, TAU_I, 0.2), (16, 100.0, TAU_I, -0.1), (1, 5.0, TAU_I, 0.0),
             (-2, 1.0, 0.0, 0.1), (8, 31.0, 0.0, 0.0))
    scenarios = [Scenario(target=m * PI, params=PtosParams(v_max=v, tau_i=tau, kappa_i=kappa_i), load=d)
                 for m, v, tau, d in cases]
    result = simulate_batch(scenarios, 0.6)
    for j, s in enumerate(scenarios):
        plant = DoubleIntegrator(b=s.plant_b, disturbance=s.load)
        plant.reset()
        trace = simulate(s.params, plant, s.target, 0.6)
        for name in ("y", "v", "u", "v_hat", "d_hat"):
            np.testing.assert_allclose(getattr(result, name)[j], getattr(trace, name), rtol=0, atol=1e-9)
        np.testing.assert_array_equal(result.mode[j], trace.mode)
    pmsm = [Scenario(target=4 * PI, params=PtosParams(v_max=20.0, tau_i=TAU_I, kappa_i=kappa_i))]
    batch = simulate_batch(pmsm, 0.1, "pmsm")
    plant = PmsmPlant()
    plant.reset()
    trace = simulate(pmsm[0].params, plant, 4 * PI, 0.1)
    np.testing.assert_allclose(batch.u[0], trace.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(batch.v[0], trace.v, rtol=0, atol=1e-9)


def test_tau_i_needs_the_zoh_observer_without_delay():
    from ptos_servo.errors import ParameterError

    with pytest.raises(ParameterError):
        PtosParams(tau_i=0.001, observer="paper")
    with pytest.raises(ParameterError):
        PtosParams(tau_i=0.001, input_delay=0.0005)


def test_switching_the_lag_model_on_takes_the_current_as_settled():
    c = PtosController(PtosParams(v_max=20.0))
    c.reset(0.0)
    out = c.step(0.0, 10.0)
    c.set_params(PtosParams(v_max=20.0, tau_i=TAU_I))
    assert c._i_hat == out.u_applied
    c.step(1e-3, 10.0)  # runs on with the model
    c.set_params(PtosParams(v_max=20.0, tau_i=2 * TAU_I))
    kept = c._i_hat
    c.set_params(PtosParams(v_max=20.0, tau_i=TAU_I))
    assert c._i_hat == kept
