"""DoubleIntegrator: exact integration of (1), disturbance, saturation, encoder, Plant protocol."""

import math

import pytest

from ptos_servo.errors import ParameterError
from ptos_sim.double_integrator import DoubleIntegrator
from ptos_sim.plant import Plant


def test_is_a_plant_and_exact_under_constant_input():
    plant = DoubleIntegrator(b=1000.0, disturbance=0.1)
    assert isinstance(plant, Plant)
    plant.reset(position=1.0, speed=2.0)
    for _ in range(100):  # 100 samples of 2 ms == one 0.2 s interval, exactly
        plant.advance(0.5, 0.002)
    t = 0.2
    assert plant.time == pytest.approx(t)
    assert plant.speed == pytest.approx(2.0 + 1000.0 * 0.6 * t, rel=1e-12)
    assert plant.position == pytest.approx(1.0 + 2.0 * t + 0.5 * 1000.0 * 0.6 * t * t, rel=1e-12)


def test_time_varying_disturbance_integrated_exactly_for_polynomials():
    plant = DoubleIntegrator(b=1.0, disturbance=lambda t: 3.0 * t * t)
    plant.reset()
    plant.advance(0.0, 2.0)
    # v = t^3, y = t^4 / 4
    assert plant.speed == pytest.approx(8.0, rel=1e-12)
    assert plant.position == pytest.approx(4.0, rel=1e-12)
    assert plant.disturbance == pytest.approx(12.0)


def test_saturation_and_encoder_quantisation():
    plant = DoubleIntegrator(b=1.0, u_max=1.5, counts_per_rev=10000)
    plant.reset()
    plant.advance(10.0, 1.0)
    assert plant.speed == pytest.approx(1.5) and plant.state()["iq"] == 1.5
    q = 2 * math.pi / 10000
    assert plant.position - q < plant.encoder_position() <= plant.position
    assert plant.encoder_position() / q == pytest.approx(round(plant.encoder_position() / q), abs=1e-6)
    plant.reset(position=2 * math.pi)
    assert plant.encoder_position() == pytest.approx(2 * math.pi)
    assert set(plant.state()) == {"angle", "speed", "iq", "id", "uq", "ud", "electrical_angle",
                                  "load_torque", "disturbance"}


@pytest.mark.parametrize("kwargs", [{"b": 0.0}, {"u_max": -1.0}, {"counts_per_rev": 0},
                                    {"disturbance": math.nan}])
def test_invalid_construction(kwargs):
    with pytest.raises(ParameterError):
        DoubleIntegrator(**kwargs)
