"""The speed stage's current-deficit model kappa_i on the paper's drive (#11.7).

The paper's drive runs a PI current loop without back-EMF feed-forward: while the axis
accelerates its integral ramps with the back-EMF p psi omega_r, so i_q trails i_q* by
kappa_i omega_r', kappa_i = p psi / (k_i f_s) (core/controller.py). The speed stage (21)
models it (the observer's estimates corrected by superposition, the gain b / (1 + kappa_i b));
checked here: kappa_i from the drive's values and measured on the simulated drive, the peak
speed <= 1.02 v_max on the paper's drive, Fig. 9 untouched (Table 2 bit-identical and the batch
kernels equal to the scalar controller with kappa_i: test_core_current_lag.py).
"""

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
from ptos_servo.core.speed_stage import speed_target
from ptos_servo.paramfile import node_section
from ptos_sim.params import PmsmConfig
from ptos_sim.pmsm import PmsmPlant

PI = math.pi
CONFIG = Path(__file__).resolve().parent.parent / "config"
#: the controller facing the simulated paper's drive (config/ptos_pmsm_drive.yaml)
DRIVE = PtosParams.from_mapping(node_section(CONFIG / "ptos_pmsm_drive.yaml", "controller"))
PAPER_DRIVE = PmsmConfig.from_yaml(CONFIG / "pmsm_60cb020c.yaml")


def _drive(v_max: float) -> PtosParams:
    return DRIVE.replace(v_max=v_max)


def test_kappa_i_is_the_drives_p_psi_over_k_i_f_s():
    motor, loop = PAPER_DRIVE.motor, PAPER_DRIVE.current_loop
    expected = motor.pole_pairs * motor.psi / (loop.ki_q * loop.f_s)
    assert DRIVE.kappa_i == pytest.approx(expected, rel=1e-4)
    assert DRIVE.kappa_i * DRIVE.b == pytest.approx(0.1395, abs=1e-4)
    assert PtosParams().kappa_i == 0.0  # the paper's model stays the default


def test_the_drive_accelerates_with_b_over_1_plus_kappa_b():
    """A constant i_q* = 1 A from rest: after the current loop's transient the acceleration is
    b / (1 + kappa_i b) i_q* (i_q = i_q* - kappa_i omega_r'), not b i_q*."""
    plant = PmsmPlant(PAPER_DRIVE)
    plant.reset()
    h = PAPER_DRIVE.current_loop.period
    speeds = []
    for _ in range(int(round(0.03 / h))):
        plant.advance(1.0, h)
        speeds.append(plant.speed)
    n = int(round(0.01 / h))
    acceleration = (speeds[-1] - speeds[-1 - n]) / (n * h)  # over 20-30 ms (speed < 30 rad/s)
    expected = DRIVE.b / (1.0 + DRIVE.kappa_i * DRIVE.b)
    assert acceleration == pytest.approx(expected, rel=0.01)
    assert acceleration < 0.9 * DRIVE.b


V_MAX = (1.0, 2.0, 5.0, 10.0, 20.0, 31.0, 60.0, 100.0)
TARGETS = (PI, 2 * PI, 4 * PI, 8 * PI, 16 * PI, -4 * PI)


def _grid(v_max: float, kappa_i: float, encoder_resolution: float = DRIVE.encoder_resolution):
    p = _drive(v_max).replace(kappa_i=kappa_i, encoder_resolution=encoder_resolution)
    scenarios = [Scenario(target=t, params=p) for t in TARGETS]
    duration = 1.2 * band_entry_time(16 * PI, p.b, p.u_max, v_max) + 0.4
    return simulate_batch(scenarios, duration, "pmsm", pmsm_config=PAPER_DRIVE, record=False).metrics


@pytest.mark.parametrize("v_max", V_MAX)
def test_paper_drive_peak_within_2_percent(v_max):
    """Peak true speed of the simulated paper's drive <= 1.02 v_max for pi..16pi and a move
    back (the long moves cruise for up to 50 s at 1 rad/s). Without kappa_i and the encoder's
    margin up to +4 %; with kappa_i alone +0.3..1.2 % from 2 rad/s up but +2.3..3.2 % at 1 rad/s
    (the encoder's quantisation, 3.2 counts a sample, ripples the cruise)."""
    m = _grid(v_max, DRIVE.kappa_i)
    assert np.all(m.overshoot_percent <= 2.0) and not np.any(np.isnan(m.settling_time))
    assert np.all(m.peak_speed <= 1.02 * v_max), m.peak_speed
    margin = _drive(v_max).quantization_margin
    assert m.peak_speed[TARGETS.index(16 * PI)] >= v_max - 1.5 * margin  # the cruise is not slowed more
    if v_max <= 31.0:
        before = _grid(v_max, 0.0, 0.0)
        assert before.peak_speed.max() > 1.025 * v_max  # the case the model is for
    if v_max >= 2.0:
        assert np.all(_grid(v_max, DRIVE.kappa_i, 0.0).peak_speed <= 1.02 * v_max)


def test_encoder_resolution_is_the_rigs_and_its_margin_the_l1_bound():
    """Delta_q = q/2 x the l1 norm of the speed loop's response to a measurement impulse:
    checked against the loop simulated by the controller itself (a unit position impulse on
    the encoder at cruise, the exact double integrator)."""
    assert DRIVE.encoder_resolution == pytest.approx(2 * PI / PAPER_DRIVE.encoder.counts_per_rev, rel=1e-12)
    p = PtosParams(v_max=1.0, encoder_resolution=DRIVE.encoder_resolution)
    bare = PtosParams(v_max=1.0)

    def cruise(kick: float) -> np.ndarray:
        c = PtosController(bare)
        c.reset(0.0)
        c.observer.reset(0.0, v_hat=1.0)
        c._sigma, c._mode = 1.0, Mode.SPEED_REGULATION
        y, v, out = 0.0, 1.0, []
        for k in range(2000):
            u = c.step(y - (kick if k == 1 else 0.0), 1e6).u_applied
            y, v = y + v * p.T + 0.5 * p.b * u * p.T**2, v + p.b * u * p.T
            out.append(v)
        return np.array(out)

    response = (cruise(1e-6) - cruise(0.0)) / 1e-6
    assert p.quantization_margin == pytest.approx(0.5 * p.encoder_resolution * np.abs(response).sum(), rel=1e-6)
    assert p.quantization_margin == pytest.approx(0.0713, abs=1e-4)
    assert speed_target(p) == pytest.approx(1.0 - 0.0713, abs=1e-4)
    assert bare.quantization_margin == 0.0 and speed_target(bare) == 1.0
    from ptos_servo.errors import ParameterError

    with pytest.raises(ParameterError, match="quantisation margin"):
        PtosParams(v_max=0.1, encoder_resolution=DRIVE.encoder_resolution)


@pytest.mark.parametrize("v_max, target", [(2.0, PI), (10.0, 4 * PI), (31.0, 4 * PI), (100.0, 16 * PI)])
def test_paper_drive_under_rated_and_reversed_load(v_max, target):
    """T_L = 0.24 N m and rated 0.64 N m opposing, then aiding: held at rest first (the axis at
    equilibrium with its load, as the demo's runs start), then the move; peak <= 1.02 v_max."""
    p = _drive(v_max)
    for load in (0.24, 0.64, -0.24):
        plant = PmsmPlant(PAPER_DRIVE, load=load)
        plant.reset()
        controller = PtosController(p)
        controller.reset(0.0)
        simulate(p, plant, 0.0, 0.3, controller=controller)
        trace = simulate(p, plant, target, target / v_max + 0.4, controller=controller)
        assert np.abs(trace.v).max() <= 1.02 * v_max, (load, np.abs(trace.v).max())
        regulating = np.flatnonzero(trace.mode == Mode.SPEED_REGULATION)
        assert regulating.size > 0


def test_fig9_unchanged_by_kappa_i():
    """v_max = inf: the speed stage is off, PTOS (11) keeps the observer's estimates."""
    scenarios = [Scenario(target=t, params=DRIVE.replace(kappa_i=k)) for k in (0.0, DRIVE.kappa_i)
                 for t in (PI, 2 * PI, 4 * PI)]
    m = simulate_batch(scenarios, 0.6, "pmsm", record=False).metrics
    np.testing.assert_array_equal(m.settling_time[:3], m.settling_time[3:])


def test_fault_keeps_the_deficit_model_fed_and_reset_clears_it():
    c = PtosController(_drive(20.0))
    c.reset(0.0)
    for k in range(20):
        c.step(0.5 * 1120 * 1.5 * (k * 0.002) ** 2 * 0.877, 10.0)
    delta, s_d = c._delta, c._def_d
    assert delta > 0.0 and s_d != 0.0
    out = c.step_fault(None)
    assert out.u_applied == 0.0 and c._def_d != s_d  # 0 A, and the shadow advanced with it
    c.reset(1.0)
    assert (c._def_v, c._def_d, c._delta) == (0.0, 0.0, 0.0)
