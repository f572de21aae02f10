"""The one range check of every parameter dataclass and function argument (pure).

Every check raises :class:`~ptos_servo.errors.ParameterError` with one message form:
``name = value: allowed range is [low, high]`` (brackets open where the bound is excluded),
so a user sees the parameter, what was given and what is allowed.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import MISSING, Field, dataclass, field, fields, is_dataclass
from typing import Any

from ptos_servo.errors import ParameterError


def check_range(
    name: str,
    value: float,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    high_open: bool = False,
    integer: bool = False,
    allow_inf: bool = False,
) -> float:
    """Return ``value`` if it is a number in the range, else raise ParameterError.

    Args:
        low, high: the bounds; ``low_open`` / ``high_open`` exclude them.
        integer: the value must be an int (bool is never a number here).
        allow_inf: +inf is allowed where ``high`` is inf (e.g. v_max = inf: no limit).
    """
    kinds = numbers.Integral if integer else numbers.Real  # numpy scalars too
    if isinstance(value, bool) or not isinstance(value, kinds):
        raise ParameterError(f"{name} = {value!r}: must be {'an integer' if integer else 'a number'}")
    finite = math.isfinite(value) or (allow_inf and value == math.inf == high)
    too_low = value <= low if low_open else value < low
    too_high = value >= high if high_open and value != math.inf else value > high
    if not finite or too_low or too_high:
        bracket_low = "(" if low_open else "["
        bracket_high = ")" if high_open or (high == math.inf and not allow_inf) else "]"
        raise ParameterError(f"{name} = {value!r}: allowed range is {bracket_low}{low}, {high}{bracket_high}")
    return value


# --- one definition per parameter -------------------------------------------------------

#: Key of a :class:`FieldSpec` in a dataclass field's ``metadata``.
SPEC_KEY = "ptos_spec"


@dataclass(frozen=True)
class FieldSpec:
    """The one definition of a parameter field: what it means, its unit, what is allowed.

    Declared once with :func:`spec_field`; the dataclass validates itself from it
    (:func:`validate_fields`), the nodes build their ROS parameter descriptors from it and
    the parameter table of doc/ros-interface.md is checked against it.

    Attributes:
        description: what the parameter is (the equation number where it has one).
        unit: SI unit ("" for dimensionless, booleans and names).
        kind: ``"float"``, ``"int"``, ``"bool"`` or ``"str"`` (from the default's type).
        low, high: allowed range of a number; ``low_open`` / ``high_open`` exclude a bound.
        allow_inf: +inf is allowed (``high`` must then be inf), e.g. v_max = inf: no limit.
        choices: the allowed values of a ``str`` field.
        read_only: a change needs a restart (the ROS descriptor says so).
    """

    description: str
    unit: str = ""
    kind: str = "float"
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    allow_inf: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False

    def check(self, name: str, value: Any) -> Any:
        """``value`` converted to the field's kind (int → float), or ParameterError."""
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise ParameterError(f"{name} = {value!r}: must be true or false")
            return value
        if self.kind == "str":
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                raise ParameterError(f"{name} = {value!r}: allowed values are {list(self.choices)}")
            return value
        integer = self.kind == "int"
        check_range(name, value, self.low, self.high, low_open=self.low_open,
                    high_open=self.high_open, integer=integer, allow_inf=self.allow_inf)
        return int(value) if integer else float(value)

    @property
    def bounded(self) -> bool:
        """True when both bounds are finite (a ROS descriptor range can state them)."""
        return math.isfinite(self.low) and math.isfinite(self.high)


def _kind_of(default: Any) -> str:
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, numbers.Integral):
        return "int"
    if isinstance(default, numbers.Real):
        return "float"
    if isinstance(default, str):
        return "str"
    raise TypeError(f"spec_field default {default!r}: a bool, int, float or str is needed")


def spec_field(default: Any, description: str, unit: str = "", **bounds: Any) -> Any:
    """A dataclass field carrying its :class:`FieldSpec` (keywords as FieldSpec's).

    Example::

        @dataclass(frozen=True)
        class P:
            b: float = spec_field(1120.0, "plant gain b of (1)", "rad/(s^2 A)",
                                  low=0.0, high=1e7, low_open=True)

            def __post_init__(self) -> None:
                validate_fields(self)
    """
    spec = FieldSpec(description, unit, kind=_kind_of(default), **bounds)
    return field(default=default, metadata={SPEC_KEY: spec})


def field_spec(f: Field[Any]) -> FieldSpec | None:
    """The :class:`FieldSpec` of a dataclass field, or None (a nested dataclass field)."""
    return f.metadata.get(SPEC_KEY)


def validate_fields(instance: Any) -> None:
    """Check every :func:`spec_field` of a frozen dataclass instance in declaration order,
    storing the converted value (an int given for a float becomes a float).

    Raises:
        ParameterError: the first field outside its definition.
    """
    for f in fields(instance):
        spec = field_spec(f)
        if spec is not None:
            object.__setattr__(instance, f.name, spec.check(f.name, getattr(instance, f.name)))


def field_specs(cls: type, prefix: str = "") -> dict[str, FieldSpec]:
    """``{dotted.name: FieldSpec}`` of a dataclass, recursing into nested dataclass fields
    (``motor.k_t``) as the ROS parameters and the parameter files name them.

    Raises:
        TypeError: a leaf field has no FieldSpec (every parameter must be defined once).
    """
    out: dict[str, FieldSpec] = {}
    for f in fields(cls):
        spec = field_spec(f)
        if spec is not None:
            out[prefix + f.name] = spec
            continue
        nested: Any = f.type if is_dataclass(f.type) else None
        if nested is None and f.default_factory is not MISSING:
            sample = f.default_factory()
            nested = type(sample) if is_dataclass(sample) else None
        if nested is None:
            raise TypeError(f"{cls.__name__}.{f.name} has no FieldSpec (use spec_field)")
        out.update(field_specs(nested, f"{prefix}{f.name}."))
    return out


def leaves(instance: Any, prefix: str = "") -> dict[str, Any]:
    """The flat ``{dotted.name: value}`` of a (nested) dataclass instance, named as
    :func:`field_specs` names the fields."""
    out: dict[str, Any] = {}
    for f in fields(instance):
        value = getattr(instance, f.name)
        if is_dataclass(value):
            out.update(leaves(value, f"{prefix}{f.name}."))
        else:
            out[prefix + f.name] = value
    return out
