"""The range check and the one definition of a parameter (:mod:`ptos_servo.validation`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from ptos_servo.errors import ParameterError
from ptos_servo.validation import (
    FieldSpec,
    check_range,
    field_spec,
    field_specs,
    spec_field,
    validate_fields,
)

# --- check_range ---------------------------------------------------------------------------


def test_closed_bounds_are_allowed_and_the_value_returned() -> None:
    assert check_range("x", 0.0, 0.0, 1.0) == 0.0
    assert check_range("x", 1, 0.0, 1.0) == 1
    assert check_range("x", -1e300) == -1e300  # no bounds: any finite number
    assert check_range("x", np.float32(0.5), 0.0, 1.0) == 0.5  # numpy scalars are numbers
    assert check_range("n", np.int64(3), 1, 5, integer=True) == 3


@pytest.mark.parametrize("value, kwargs, message", [
    (0.0, dict(low=0.0, low_open=True), "x = 0.0: allowed range is (0.0, 1.0]"),
    (1.0, dict(high_open=True), "x = 1.0: allowed range is [0.0, 1.0)"),
    (-0.1, {}, "x = -0.1: allowed range is [0.0, 1.0]"),
    (1.5, {}, "x = 1.5: allowed range is [0.0, 1.0]"),
    (math.nan, {}, "x = nan: allowed range is [0.0, 1.0]"),
])
def test_the_message_names_value_and_range(value: float, kwargs: dict, message: str) -> None:
    bounds = {"low": 0.0, "high": 1.0, **kwargs}
    low, high = bounds.pop("low"), bounds.pop("high")
    with pytest.raises(ParameterError) as info:
        check_range("x", value, low, high, **bounds)
    assert str(info.value) == message


def test_infinity_only_where_allowed() -> None:
    assert check_range("v_max", math.inf, 0.0, low_open=True, allow_inf=True) == math.inf
    with pytest.raises(ParameterError, match=r"\(0.0, inf\)"):
        check_range("v_max", math.inf, 0.0, low_open=True)
    with pytest.raises(ParameterError, match="-inf"):  # -inf never, even with allow_inf
        check_range("v_max", -math.inf, allow_inf=True)
    with pytest.raises(ParameterError):  # allow_inf needs an infinite upper bound
        check_range("v_max", math.inf, 0.0, 10.0, allow_inf=True)


@pytest.mark.parametrize("value", [True, "1.0", None, [1.0], 1 + 0j])
def test_non_numbers_are_refused(value: object) -> None:
    with pytest.raises(ParameterError, match="must be a number"):
        check_range("x", value)  # type: ignore[arg-type]


def test_integer_checks() -> None:
    with pytest.raises(ParameterError, match="must be an integer"):
        check_range("n", 2.0, integer=True)
    with pytest.raises(ParameterError, match="must be an integer"):
        check_range("n", False, integer=True)
    with pytest.raises(ParameterError, match=r"\[1, 100\]"):
        check_range("n", 0, 1, 100, integer=True)


def test_parameter_error_is_a_value_error() -> None:
    with pytest.raises(ValueError):
        check_range("x", -1.0, 0.0)


# --- FieldSpec / spec_field / validate_fields / field_specs -------------------------------


@dataclass(frozen=True)
class Inner:
    k_t: float = spec_field(0.712, "torque constant", "N m/A", low=0.0, high=10.0, low_open=True)
    counts: int = spec_field(10000, "encoder counts per revolution", low=1, high=2**31)

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass(frozen=True)
class Outer:
    b: float = spec_field(1120.0, "plant gain b of (1)", "rad/(s^2 A)", low=0.0, high=1e7,
                          low_open=True)
    v_max: float = spec_field(math.inf, "speed limit v_m", "rad/s", low=0.0, low_open=True,
                              allow_inf=True)
    observer: str = spec_field("zoh", "observer variant", choices=("zoh", "paper"))
    enabled: bool = spec_field(True, "stage on", read_only=True)
    inner: Inner = field(default_factory=Inner)

    def __post_init__(self) -> None:
        validate_fields(self)


def test_spec_field_infers_the_kind_and_keeps_the_definition() -> None:
    specs = field_specs(Outer)
    assert list(specs) == ["b", "v_max", "observer", "enabled", "inner.k_t", "inner.counts"]
    assert specs["b"] == FieldSpec("plant gain b of (1)", "rad/(s^2 A)", kind="float", low=0.0,
                                   high=1e7, low_open=True)
    assert specs["inner.counts"].kind == "int" and specs["enabled"].kind == "bool"
    assert specs["observer"].kind == "str" and specs["observer"].choices == ("zoh", "paper")
    assert specs["enabled"].read_only and not specs["b"].read_only
    assert specs["b"].bounded and not specs["v_max"].bounded
    assert field_spec(Outer.__dataclass_fields__["inner"]) is None  # nested: no spec of its own


def test_validate_fields_converts_and_refuses() -> None:
    p = Outer(b=840, inner=Inner(counts=4096))
    assert p.b == 840.0 and type(p.b) is float  # an int given for a float becomes a float
    assert type(p.inner.counts) is int
    assert Outer(v_max=math.inf).v_max == math.inf
    for bad, name in ((dict(b=0.0), "b"), (dict(b=math.nan), "b"), (dict(observer="exact"), "observer"),
                      (dict(enabled=1), "enabled"), (dict(v_max=-1.0), "v_max")):
        with pytest.raises(ParameterError, match=name):
            Outer(**bad)
    with pytest.raises(ParameterError, match="counts"):
        Inner(counts=2.5)
    with pytest.raises(ParameterError, match=r"allowed values are \['zoh', 'paper'\]"):
        Outer(observer="ZOH")


def test_field_spec_check_by_kind() -> None:
    assert FieldSpec("a flag", kind="bool").check("f", False) is False
    assert FieldSpec("a name", kind="str").check("s", "anything") == "anything"  # no choices
    assert FieldSpec("n", kind="int", low=0, high=9).check("n", np.int32(4)) == 4
    with pytest.raises(ParameterError, match="true or false"):
        FieldSpec("a flag", kind="bool").check("f", "true")


def test_every_leaf_needs_a_definition() -> None:
    @dataclass(frozen=True)
    class Undocumented:
        x: float = 1.0

    with pytest.raises(TypeError, match="Undocumented.x has no FieldSpec"):
        field_specs(Undocumented)
    with pytest.raises(TypeError, match="spec_field default"):
        spec_field(None, "no kind")
    assert list(field_specs(Inner, prefix="motor.")) == ["motor.k_t", "motor.counts"]
