"""Measured sample timing (sample_timing = "measured"): the observer over each measured
interval dt with the command as it acted (piecewise constant, changing when each command
arrived).

Checked against closed forms: at dt = T with the commands at their nominal instants the
measured update is the nominal recursion; on a plant sampled at jittered instants whose
commands arrive after varying delays (with and without a current lag, and through a stall
answered in a burst) the controller's observer is exact after its transient where the
nominal one is not; lockstep timing changes nothing, bit for bit."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from ptos_servo.core.controller import PtosController
from ptos_servo.core.metrics import settling_time
from ptos_servo.core.observer import ExtendedStateObserver, SampleTiming, input_motion
from ptos_servo.core.sampled import delayed_zoh_model, sampled_gain
from ptos_servo.core.params import PtosParams
from ptos_servo.drive.loop import ControlLoop
from ptos_servo.errors import ParameterError
from ptos_servo.supervision import SupervisionParams
from ptos_sim.double_integrator import DoubleIntegrator

P = PtosParams(sample_timing="measured")
D = 0.2  # A, constant lumped disturbance


def _schedule(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Jittered intervals dt (T +- 30 %), delays tau in [0.05, 0.6] T (so the commands act
    in the order sent, as a controller's do), commands u [A]."""
    rng = np.random.default_rng(seed)
    dt = P.T * rng.uniform(0.7, 1.3, n)
    tau = P.T * rng.uniform(0.05, 0.6, n)
    u = rng.uniform(-1.0, 1.0, n)
    return dt, tau, u


def test_sampled_gain_is_the_designs_gain():
    for dt in (0.5e-3, 2e-3, 3.7e-3):
        np.testing.assert_allclose(sampled_gain(P.b, dt, P.omega_o),
                                   delayed_zoh_model(P.b, dt, P.omega_o).L, rtol=1e-14)


@pytest.mark.parametrize("tau_i, delay", [(0.0, 0.0), (0.0, 0.0007), (0.0015, 0.0)])
def test_measured_update_at_the_nominal_timing_is_the_nominal_recursion(tau_i, delay):
    params = PtosParams(tau_i=tau_i, input_delay=delay)
    nominal, measured = ExtendedStateObserver(params), ExtendedStateObserver(params)
    rng = np.random.default_rng(3)
    y, u_older, i_hat = 0.0, 0.0, 0.0
    for _ in range(200):
        y += rng.normal(0.0, 0.01)
        u = rng.uniform(-1.5, 1.5)
        q = i_hat - u if tau_i else 0.0
        expected = nominal.update(y, u, q)
        commands = ((0.0, u_older), (delay, u)) if delay else ((0.0, u),)
        timing = SampleTiming(params.T, commands)
        motion_y, motion_v, i_end = input_motion(params.b, timing, tau_i, i_hat)
        got = measured.update_measured(y, params.T, motion_y, motion_v, u)
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
        u_older, i_hat = u, i_end


def _run_controller(params: PtosParams, plant_step, n: int, seed: int, stall: range = range(0),
                    u: np.ndarray | None = None):
    """The controller's observer on a plant sampled at jittered stamps t_k whose commands
    act when they arrive, tau_k after their sample; the samples of ``stall`` are answered
    late, in a burst after the stall (each 10 us after the one before). ``plant_step(u, h)``
    advances the plant with u held for h [s] and returns (y, v); ``u``: the commands
    (default random). Per sample: (v_hat - v, d_hat - D) of the controller's observer."""
    dt, tau, random_u = _schedule(n, seed)
    u = random_u if u is None else u
    stamps = np.concatenate([[0.0], np.cumsum(dt)])  # sample k at stamps[k + 1]
    acts = stamps[1:] + tau
    if stall:
        acts[stall.start:stall.stop] = stamps[stall.stop] + 1e-5 * np.arange(1, len(stall) + 1)
        acts[stall.stop:] = np.maximum(acts[stall.stop:], acts[stall.stop - 1] + 1e-5)
    controller = PtosController(params)
    controller.reset(0.0)
    errors, acting = [], 0.0
    y, v = plant_step(0.0, 0.0)
    for k in range(n):
        start, end = stamps[k], stamps[k + 1]
        sent = [(a - start, c) for a, c in zip(acts[:k], u[:k]) if start < a < end]
        commands = ((0.0, acting), *sent)
        for (s0, c), s1 in zip(commands, [c[0] for c in sent] + [end - start]):
            y, v = plant_step(c, s1 - s0)
        acting = commands[-1][1]
        if params.sample_timing == "measured":
            controller._observe_measured(y, SampleTiming(end - start, commands))
        else:  # each command acting at its sample, every interval T
            controller._observe_lagged(y, controller._u_prev) if params.tau_i else \
                controller.observer.update(y, controller._u_prev)
        controller._u_prev = float(u[k])  # the command it sends (the test drives u)
        errors.append((controller.observer.v_hat - v, controller.observer.d_hat - D))
    return np.array(errors)


def test_jittered_plant_with_varying_delays_is_observed_exactly():
    plant = DoubleIntegrator(b=P.b, disturbance=D)
    plant.reset(position=0.0, speed=3.0)

    def step(u: float, h: float) -> tuple[float, float]:
        plant.advance(u, h)
        return plant.position, plant.speed

    errors = _run_controller(P, step, 400, seed=1)
    late = np.abs(errors[-100:])
    assert late[:, 0].max() < 1e-8 and late[:, 1].max() < 1e-10  # exact after the transient
    plant.reset(position=0.0, speed=3.0)
    nominal = np.abs(_run_controller(PtosParams(), step, 400, seed=1)[-100:])
    assert nominal[:, 0].max() > 1.0 and nominal[:, 1].max() > 0.05  # the nominal model is not


def _lag_plant_step(x: np.ndarray, u: float, h: float, tau_i: float) -> np.ndarray:
    """x = [y, v, i] of y' = v, v' = b (i + D), i' = (u - i)/tau_i over h with u held (exact)."""
    a = np.zeros((5, 5))
    a[0, 1] = 1.0
    a[1, 2], a[1, 4] = P.b, P.b * D
    a[2, 2], a[2, 3] = -1.0 / tau_i, 1.0 / tau_i
    z = expm(a * h) @ np.array([*x, u, 1.0])
    return z[:3]


def test_a_stall_answered_in_a_burst_is_observed_as_it_acted():
    """Samples 100-112 (26 ms) answered late, as a controller held up by the machine: the
    old command (accelerating) acted through the stall, the braking commands answering it
    only after; the measured model stays exact, the nominal one (each command at its
    sample) books the difference in d_hat."""
    plant = DoubleIntegrator(b=P.b, disturbance=D)

    def step(u: float, h: float) -> tuple[float, float]:
        plant.advance(u, h)
        return plant.position, plant.speed

    u = np.where(np.arange(300) < 100, 1.5, -1.5)  # accelerating, braking from sample 100
    plant.reset(position=0.0, speed=3.0)
    errors = _run_controller(P, step, 300, seed=5, stall=range(100, 113), u=u)
    assert np.abs(errors[100:]).max() < 1e-6  # d_hat [A] unmoved through the stall
    plant.reset(position=0.0, speed=3.0)
    nominal = _run_controller(PtosParams(), step, 300, seed=5, stall=range(100, 113), u=u)
    assert np.abs(nominal[100:150, 1]).max() > 1.0


def test_jittered_plant_with_a_current_lag_is_observed_exactly():
    tau_i = 0.0015
    x = np.array([0.0, 2.0, 0.0])

    def step(u: float, h: float) -> tuple[float, float]:
        nonlocal x
        x = _lag_plant_step(x, u, h, tau_i)
        return float(x[0]), float(x[1])

    errors = _run_controller(P.replace(tau_i=tau_i), step, 300, seed=2)
    late = np.abs(errors[-100:])
    assert late[:, 0].max() < 1e-7 and late[:, 1].max() < 1e-9


def test_lockstep_timing_is_the_nominal_loop_bit_for_bit():
    """Lockstep stamps are exact multiples of T and the latency is 0: measured timing takes
    the nominal matrices and no lead, the commands are those of the nominal loop to the bit."""
    def run(params: PtosParams) -> list[float]:
        loop = ControlLoop(params, SupervisionParams(), now=0.0)
        plant = DoubleIntegrator(b=params.b, disturbance=D)
        loop.setpoint(2.0 * math.pi, 0.0)
        commands = []
        for k in range(400):
            t = k * params.T
            out = loop.on_sample(plant.encoder_position(), t, t)
            loop.commanded(0.0, out.u_applied)
            plant.advance(out.u_applied, params.T)
            commands.append(out.u_applied)
        return commands

    assert run(P) == run(PtosParams())


def test_measured_timing_of_a_jittered_loop():
    """A realtime-like loop (stamps T +- 30 %, command delays 0.1-0.9 of the interval): the
    measured timing's velocity estimate tracks the true speed far closer than the nominal."""
    dt, tau, _ = _schedule(300, seed=4)

    def run(params: PtosParams) -> float:
        loop = ControlLoop(params, SupervisionParams(), now=0.0)
        plant = DoubleIntegrator(b=params.b, disturbance=D)
        loop.setpoint(2.0 * math.pi, 0.0)
        t, u_prev, errors = 0.0, 0.0, []
        for k in range(len(dt)):
            out = loop.on_sample(plant.encoder_position(), t, t)
            loop.commanded(tau[k], out.u_applied)
            errors.append(out.v_hat - plant.speed)
            plant.advance(u_prev, tau[k])
            plant.advance(out.u_applied, dt[k] - tau[k])
            u_prev, t = out.u_applied, t + dt[k]
        return float(np.sqrt(np.mean(np.square(errors[50:]))))

    measured, nominal = run(P), run(PtosParams())
    assert measured < 0.5 * nominal, (measured, nominal)


def test_measured_timing_needs_the_zoh_observer():
    with pytest.raises(ParameterError, match="sample_timing"):
        PtosParams(sample_timing="measured", observer="paper")
    with pytest.raises(ParameterError, match="sample_timing"):
        PtosParams(sample_timing="sometimes")


def test_measured_timing_lets_the_current_lag_take_a_delivery_delay():
    """With measured timing each command acts at its publication + input_delay, the lag
    model included; the nominal lag recursion has no delay and refuses one."""
    params = PtosParams(tau_i=0.0015, input_delay=0.0001, sample_timing="measured")
    controller = PtosController(params)
    controller.reset(0.0)
    # the commands at their nominal instants are still not the nominal (delay-free) lag
    assert not controller._nominal(SampleTiming(params.T, ((0.0, 0.0), (0.0001, 0.0))))
    with pytest.raises(ParameterError, match="tau_i"):
        PtosParams(tau_i=0.0015, input_delay=0.0001)


def _delayed_move(params: PtosParams, tau: float, measured: bool, target: float = 2 * math.pi,
                  duration: float = 0.5) -> float:
    """Settling time [s] of a move on the double integrator whose commands act tau after
    their sample; ``measured``: the controller told so (timing and lead tau)."""
    plant = DoubleIntegrator(b=params.b, u_max=params.u_max)
    plant.reset()
    controller = PtosController(params)
    controller.reset(0.0)
    n = int(round(duration / params.T))
    t, y, u_older, u_prev = np.arange(n) * params.T, np.empty(n), 0.0, 0.0
    for k in range(n):
        y[k] = plant.position
        timing = SampleTiming(params.T, ((0.0, u_older), (tau, u_prev)), tau) if measured else None
        u = controller.step(plant.encoder_position(), target, timing).u_applied
        plant.advance(u_prev, tau)
        plant.advance(u, params.T - tau)
        u_older, u_prev = u_prev, u
    return settling_time(t, y, target, 0.0)


@pytest.mark.parametrize("tau", [0.0007, 0.0012])
def test_the_lead_makes_a_delayed_move_the_undelayed_one_late_by_the_delay(tau):
    """With the law acting on the state predicted to when its command acts (and the exact
    observer), the loop acts as the undelayed one sampled tau later: the same move, late
    by tau (to the settling time's interpolation between samples)."""
    undelayed = _delayed_move(PtosParams(), 0.0, measured=False)
    led = _delayed_move(PtosParams(sample_timing="measured"), tau, measured=True)
    assert led - undelayed == pytest.approx(tau, abs=0.02 * tau)


@pytest.mark.parametrize("latency", [math.nan, -0.003, 5.0])
def test_an_implausible_latency_counts_as_none(latency):
    """A stamp of another clock (a replayed bag, another machine) gives no measured delay:
    the command counts as acting at its sample (plus input_delay)."""
    loop = ControlLoop(P, SupervisionParams(), now=0.0)
    loop.on_sample(0.0, 0.0, 0.0)
    loop.commanded(latency, 0.7)
    loop.receive(0.0, P.T, P.T)
    timing = loop._timing()
    assert timing.commands == ((0.0, 0.7),) and timing.lead == 0.0
