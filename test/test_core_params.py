"""PtosParams: validation, derived gains (5)-(6), (8), (19)-(20), construction from YAML."""

import math
from pathlib import Path

import pytest

from ptos_servo.core.params import PtosParams
from ptos_servo.errors import ParameterError

CONFIG = Path(__file__).resolve().parent.parent / "config" / "ptos_paper.yaml"


def test_paper_gains():
    p = PtosParams()
    # the paper's Section 5: k1 = 1.52, k2 = 0.05894, J_p = 30.95, omega_n = 41.3
    assert p.k1 == pytest.approx(1.52, abs=5e-4)
    assert p.k2 == pytest.approx(0.05894, abs=5e-6)
    assert p.J_p == pytest.approx(30.95, abs=5e-3)
    assert p.omega_n == pytest.approx(41.3, abs=0.05)


def test_gain_identities():
    p = PtosParams(b=900.0, u_max=2.0, zeta=0.7, y_l=0.5, alpha=0.8)
    assert p.J_p == pytest.approx(math.sqrt(p.b * p.alpha * p.u_max * p.y_l / 2.0), rel=1e-12)
    assert p.omega_n == pytest.approx(p.zeta * math.sqrt(2 * p.b * p.alpha * p.u_max / p.y_l), rel=1e-12)
    # linear zone s^2 + b k2 s + b k1 has damping zeta
    assert p.b * p.k2 / (2 * math.sqrt(p.b * p.k1)) == pytest.approx(p.zeta, rel=1e-12)
    # f_p continuous at y_l: (k1/k2) y_l == sqrt(2 b alpha u_max y_l) - J_p
    assert p.k1 / p.k2 * p.y_l == pytest.approx(math.sqrt(2 * p.b * p.alpha * p.u_max * p.y_l) - p.J_p, rel=1e-12)


def test_speed_constraint_distances():
    p = PtosParams(v_max=100.0)
    assert p.r_m == pytest.approx(1e4 / (1120 * 1.5))
    assert p.r_hat_m == pytest.approx(1e4 / (1120 * 0.95 * 1.5))
    assert p.e_m == pytest.approx(p.r_hat_m / 2 + 1.2)
    assert p.speed_limited
    assert not PtosParams().speed_limited and math.isinf(PtosParams().e_m)


@pytest.mark.parametrize(
    "name, value",
    [
        ("alpha", 0.0), ("alpha", 1.0), ("alpha", 1.5), ("zeta", 0.0), ("zeta", -1.0),
        ("y_l", 0.0), ("u_max", -1.5), ("b", 0.0), ("T", 0.0), ("omega_o", 0.0),
        ("omega_o", 400.0), ("v_max", 0.0), ("v_max", -5.0), ("k_p", 0.0),
        ("b", math.nan), ("zeta", math.inf), ("T", math.inf), ("v_max", math.nan),
    ],
)
def test_invalid_values_name_parameter_and_range(name, value):
    with pytest.raises(ParameterError) as info:
        PtosParams(**{name: value})
    message = str(info.value)
    assert name in message and "allowed range" in message


def test_omega_o_criterion_scales_with_T():
    # omega_o <= 2 pi / (10 T): 314 rad/s at T = 2 ms, 628 rad/s at 1 ms
    PtosParams(omega_o=314.0)
    with pytest.raises(ParameterError, match="omega_o"):
        PtosParams(omega_o=315.0)
    PtosParams(omega_o=600.0, T=0.001)


def test_observer_and_types():
    with pytest.raises(ParameterError, match="observer"):
        PtosParams(observer="euler")
    with pytest.raises(ParameterError, match="b"):
        PtosParams(b="1120")
    assert isinstance(PtosParams(b=1000).b, float)


def test_from_mapping_and_unknown_keys():
    p = PtosParams.from_mapping({"b": 840.0, "v_max": None})
    assert p.b == 840.0 and math.isinf(p.v_max)
    with pytest.raises(ParameterError, match="omega"):
        PtosParams.from_mapping({"omega": 100.0})
    with pytest.raises(ParameterError, match="did you mean 'omega_o'"):
        PtosParams.from_mapping({"omega": 100.0})


def test_u_max_at_most_the_drive_current_limit():
    # the paper motor's peak, ASSUMED 3 x rated (0.64 N m / 0.712 N m/A = 0.9 A)
    assert PtosParams().current_limit == pytest.approx(3 * 0.64 / 0.712, abs=0.01)
    assert PtosParams(u_max=2.7).u_max == 2.7
    for u_max in (2.71, 100.0):
        with pytest.raises(ParameterError, match="u_max .*current_limit = 2.7"):
            PtosParams(u_max=u_max)
    assert PtosParams(u_max=5.0, current_limit=10.0).k1 > 0
    with pytest.raises(ParameterError, match="current_limit"):
        PtosParams(current_limit=0.0)


def test_every_field_is_defined_once_with_its_unit_and_range():
    from dataclasses import fields

    from ptos_servo.validation import field_specs

    specs = field_specs(PtosParams)
    assert list(specs) == [f.name for f in fields(PtosParams)]
    assert specs["T"].read_only and specs["current_limit"].read_only
    assert (specs["b"].unit, specs["omega_o"].unit, specs["u_max"].unit) == ("rad/(s^2 A)", "rad/s", "A")
    for name, spec in specs.items():  # the defaults are inside their own definitions
        assert spec.check(name, getattr(PtosParams(), name)) == getattr(PtosParams(), name)


def test_yaml_holds_the_paper_values(tmp_path):
    assert PtosParams.from_yaml(CONFIG) == PtosParams()
    bad = tmp_path / "bad.yaml"
    bad.write_text("b: 1.0\n")
    with pytest.raises(ParameterError, match="controller.ros__parameters"):
        PtosParams.from_yaml(bad)
    with pytest.raises(ParameterError):
        PtosParams.from_yaml(tmp_path / "missing.yaml")


def test_replace_validates():
    assert PtosParams().replace(v_max=150.0).v_max == 150.0
    with pytest.raises(ParameterError):
        PtosParams().replace(alpha=2.0)
