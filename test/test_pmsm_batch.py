"""The numpy batch steps N motors exactly as N single plants would."""

from __future__ import annotations

import numpy as np
import pytest

from ptos_servo.errors import ParameterError
from ptos_sim.batch import PmsmBatch
from ptos_sim.params import CurrentLoopParams, EncoderParams, MotorParams, PmsmConfig
from ptos_sim.pmsm import PmsmPlant

CONFIGS = [
    PmsmConfig(),
    PmsmConfig(motor=MotorParams(b=840.0, R_s=4.0), load_torque=0.24),
    PmsmConfig(motor=MotorParams(b=1400.0, k_b=1e-3, coulomb=0.02), load_torque=-0.1),
    PmsmConfig(current_loop=CurrentLoopParams(kp_q=30.0, decoupling=True, anti_windup=False)),
    PmsmConfig(motor=MotorParams(v_dc=120.0), encoder=EncoderParams(counts_per_rev=4096)),
]


def reference_profile(k: int) -> np.ndarray:
    """Different i_q* per motor, saturating the inverter for the 120 V motor."""
    return np.array([1.5, -1.0, 0.8, 1.2, 1.5]) * (1.0 if k < 60 else -1.0)


def test_batch_equals_single_motors() -> None:
    batch = PmsmBatch(CONFIGS)
    singles = [PmsmPlant(c) for c in CONFIGS]
    for k in range(100):
        refs = reference_profile(k)
        batch.advance(refs, 0.002)
        for plant, ref in zip(singles, refs):
            plant.advance(float(ref), 0.002)
    state = batch.state()
    for i, plant in enumerate(singles):
        single = plant.state()
        for key in single:
            assert state[key][i] == pytest.approx(single[key], rel=1e-9, abs=1e-9), (i, key)
        assert batch.encoder_position()[i] == pytest.approx(plant.encoder_position(), abs=1e-12)
        assert batch.disturbance[i] == pytest.approx(plant.disturbance, rel=1e-12)
    assert batch.time == pytest.approx(singles[0].time)
    assert np.ptp(state["angle"]) > 1.0  # the motors really differ


def test_batch_of_identical_motors_with_scalar_reference_and_reset() -> None:
    batch = PmsmBatch([PmsmConfig()] * 3, load=[0.0, 0.1, 0.2])
    batch.reset(position=[0.0, 1.0, 2.0])
    batch.advance(1.0, 0.01)
    assert np.all(np.diff(batch.position) > 0.9)
    assert batch.disturbance == pytest.approx(-np.array([0.0, 0.1, 0.2]) / 0.712)
    with pytest.raises(ParameterError):
        batch.advance([1.0, np.nan, 0.0], 0.002)
    with pytest.raises(ParameterError):
        PmsmBatch([])
    with pytest.raises(ParameterError):
        PmsmBatch([PmsmConfig(), PmsmConfig(current_loop=CurrentLoopParams(f_s=10000.0))])
