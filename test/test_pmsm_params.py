"""PMSM simulator parameters: validation, the YAML file, and no rclpy in ptos_sim."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from ptos_servo.errors import ParameterError
from ptos_sim.params import CurrentLoopParams, EncoderParams, MotorParams, PmsmConfig

CONFIG = Path(__file__).resolve().parent.parent / "config" / "pmsm_60cb020c.yaml"


def test_defaults_are_the_rig_with_derived_psi_and_inertia() -> None:
    m = MotorParams()
    assert m.pole_pairs == 4 and m.k_t == 0.712 and m.b == 1120.0
    assert m.psi == pytest.approx(0.712 / 6.0, rel=1e-12)
    assert m.J == pytest.approx(6.357e-4, rel=1e-3)  # Section 5: J = k_t / b ≈ 6.36e-4
    assert 1.5 * m.pole_pairs * m.psi == pytest.approx(m.k_t, rel=1e-12)
    assert m.u_dq_max == pytest.approx(311.0 / math.sqrt(3.0), rel=1e-12)
    loop = CurrentLoopParams()
    assert (loop.kp_q, loop.ki_q, loop.kd_q) == (19.053, 0.1905, 18.1)  # Table 1
    assert (loop.kp_d, loop.ki_d, loop.kd_d) == (43.301, 0.1443, 0.0)
    assert loop.period == pytest.approx(50e-6, rel=1e-12)
    assert EncoderParams().resolution == pytest.approx(2 * math.pi / 10000, rel=1e-12)


def test_yaml_holds_the_defaults() -> None:
    assert PmsmConfig.from_yaml(CONFIG) == PmsmConfig()


@pytest.mark.parametrize(
    "kind, kwargs, name",
    [
        (MotorParams, {"R_s": 0.0}, "R_s"),
        (MotorParams, {"L_q": -1e-3}, "L_q"),
        (MotorParams, {"b": math.nan}, "b"),
        (MotorParams, {"k_t": math.inf}, "k_t"),
        (MotorParams, {"pole_pairs": 0}, "pole_pairs"),
        (MotorParams, {"pole_pairs": 4.0}, "pole_pairs"),
        (MotorParams, {"v_dc": -311.0}, "v_dc"),
        (MotorParams, {"k_b": -0.1}, "k_b"),
        (MotorParams, {"coulomb": -0.1}, "coulomb"),
        (CurrentLoopParams, {"kp_q": -1.0}, "kp_q"),
        (CurrentLoopParams, {"f_s": 0.0}, "f_s"),
        (CurrentLoopParams, {"anti_windup": 1}, "anti_windup"),
        (EncoderParams, {"counts_per_rev": 0}, "counts_per_rev"),
        (EncoderParams, {"noise_std": -1e-3}, "noise_std"),
        (PmsmConfig, {"load_torque": math.nan}, "load_torque"),
    ],
)
def test_bad_parameters_raise_naming_the_parameter(kind: type, kwargs: dict, name: str) -> None:
    with pytest.raises(ParameterError, match=name):
        kind(**kwargs)


def test_from_mapping_rejects_unknown_keys_and_yaml_without_section(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="R_x"):
        PmsmConfig.from_mapping({"motor": {"R_x": 1.0}})
    with pytest.raises(ParameterError, match="inverter"):
        PmsmConfig.from_mapping({"inverter": {}})
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller:\n  ros__parameters:\n    T: 0.002\n")
    with pytest.raises(ParameterError, match="simulator"):
        PmsmConfig.from_yaml(bad)
    with pytest.raises(ParameterError, match="cannot read"):
        PmsmConfig.from_yaml(tmp_path / "missing.yaml")
    custom = tmp_path / "custom.yaml"
    custom.write_text("simulator:\n  ros__parameters:\n    motor: {R_s: 2.5}\n    load_torque: 0.1\n")
    config = PmsmConfig.from_yaml(custom)
    assert config.motor.R_s == 2.5 and config.load_torque == 0.1
    assert config.motor.L_q == MotorParams().L_q


def test_every_field_defined_once_and_only_the_load_changeable_at_run_time() -> None:
    from ptos_servo.validation import field_specs

    specs = field_specs(PmsmConfig)
    assert len(specs) == 9 + 9 + 3 + 1 and "motor.k_t" in specs and "encoder.seed" in specs
    assert [name for name, spec in specs.items() if not spec.read_only] == ["load_torque"]
    assert specs["motor.b"].high == 1e6 and specs["motor.R_s"].unit == "ohm"
    with pytest.raises(ParameterError, match="did you mean 'motor.R_s'"):
        PmsmConfig.from_mapping({"motor": {"R_x": 1.0}})


def test_importing_ptos_sim_does_not_load_rclpy() -> None:
    code = (
        "import sys, ptos_sim, ptos_sim.pmsm, ptos_sim.batch, ptos_sim.load, ptos_sim.encoder;"
        "sys.exit(1 if 'rclpy' in sys.modules else 0)"
    )
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 0
