"""Encoder quantisation and noise; load profiles and the reported disturbance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ptos_servo.errors import ParameterError
from ptos_sim.encoder import Encoder
from ptos_sim.load import ConstantLoad, StepLoad, as_load
from ptos_sim.params import EncoderParams, PmsmConfig
from ptos_sim.pmsm import PmsmPlant

COUNT = 2 * math.pi / 10000


def test_encoder_floors_to_whole_counts() -> None:
    enc = Encoder()
    for theta in np.linspace(-7.0, 7.0, 1001):
        y = enc.measure(float(theta))
        assert 0.0 <= theta - y < COUNT + 1e-15
        assert abs(y / COUNT - round(y / COUNT)) < 1e-9
    assert enc.counts(2 * math.pi) == 10000
    assert enc.counts(-1e-9) == -1
    assert Encoder(EncoderParams(counts_per_rev=2048)).measure(1.0) == pytest.approx(
        math.floor(1.0 / (2 * math.pi / 2048)) * 2 * math.pi / 2048
    )


def test_encoder_noise_is_seeded_and_has_the_given_spread() -> None:
    params = EncoderParams(noise_std=5 * COUNT, seed=7)
    a = [Encoder(params).measure(1.0) for _ in range(1)]
    enc, again = Encoder(params), Encoder(params)
    first = [enc.measure(1.0) for _ in range(2000)]
    assert first == [again.measure(1.0) for _ in range(2000)]
    assert a[0] == first[0]
    assert np.std(first) == pytest.approx(5 * COUNT, rel=0.1)
    assert np.mean(first) == pytest.approx(1.0 - COUNT / 2, abs=COUNT)  # floor: −½ count bias
    enc.reset()
    assert enc.measure(1.0) == first[0]


def test_plant_reports_encoder_reading_not_true_position() -> None:
    plant = PmsmPlant()
    plant.reset(position=1.00003)
    assert plant.position == 1.00003
    assert plant.encoder_position() == math.floor(1.00003 / COUNT) * COUNT


def test_step_load_and_function_load() -> None:
    steps = StepLoad(0.1, times=(0.01, 0.02), levels=(0.24, 0.64))
    assert [steps(t, 0.0) for t in (0.0, 0.00999, 0.01, 0.015, 0.02, 5.0)] == [
        0.1, 0.1, 0.24, 0.24, 0.64, 0.64]
    plant = PmsmPlant(PmsmConfig(), load=steps)
    plant.advance(0.0, 0.012)
    assert plant.state()["load_torque"] == 0.24
    assert plant.disturbance == pytest.approx(-0.24 / 0.712, rel=1e-12)
    # a speed-dependent load (a fan: T_L = c ω²) is a function of (t, ω_r)
    fan = PmsmPlant(load=lambda t, w: 1e-5 * w * abs(w))
    for _ in range(50):
        fan.advance(1.5, 0.002)
    assert fan.state()["load_torque"] == pytest.approx(1e-5 * fan.speed**2, rel=1e-12)
    assert fan.disturbance == pytest.approx(-1e-5 * fan.speed**2 / 0.712, rel=1e-12)


def test_load_validation() -> None:
    with pytest.raises(ParameterError, match="increase"):
        StepLoad(0.0, times=(0.2, 0.1), levels=(1.0, 2.0))
    with pytest.raises(ParameterError, match="levels"):
        StepLoad(0.0, times=(0.1,), levels=())
    with pytest.raises(ParameterError):
        ConstantLoad(math.inf)
    with pytest.raises(ParameterError):
        as_load("heavy")  # type: ignore[arg-type]
    assert as_load(0.3)(1.0, 2.0) == 0.3
    with pytest.raises(ParameterError):
        PmsmPlant().advance(math.nan, 0.002)
