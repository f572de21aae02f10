"""ROS parameters from a frozen, self-validating dataclass (shared by every node).

:class:`DataclassParameters` declares one ROS parameter per leaf field of a dataclass
(nested dataclass fields become dotted names, ``motor.k_t``, as a ROS parameter file's
nested keys do), each with a :class:`ParameterDescriptor` (description with the unit,
``FloatingPointRange``/``IntegerRange`` where bounded, ``read_only`` where a change needs a
restart, ``additional_constraints`` with the exact allowed range or values). The one
definition of each field is its :class:`~ptos_servo.validation.FieldSpec`
(:func:`~ptos_servo.validation.spec_field`). Values come from the defaults, overridden by
``--params-file``/``-p``; :func:`reject_undeclared`, called once by a node after all its
declarations, refuses an override that names no declared parameter (a misspelt name).

Run-time changes are validated by building a new dataclass from the current values plus the
change; a :class:`~ptos_servo.errors.ParameterError` rejects the whole request with
``SetParametersResult(successful=False, reason=str(err))``. An accepted value is only
*pending*: the node takes it with :meth:`DataclassParameters.take_pending` between two
cycles, so a cycle never sees half an update.
"""

from __future__ import annotations

import math
from dataclasses import fields, is_dataclass
from typing import Any, Generic, Mapping, TypeVar

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter

from ptos_servo.errors import ParameterError
from ptos_servo.paramdoc import allowed_text
from ptos_servo.paramfile import unknown_names
from ptos_servo.validation import FieldSpec, field_specs, leaves

D = TypeVar("D")


#: Node attribute listing the node's :class:`DataclassParameters` (see :func:`parameter_groups`).
_GROUPS_ATTRIBUTE = "_ptos_parameter_groups"

#: Parameters rclpy itself may take from overrides without a DataclassParameters declaring
#: them (use_sim_time is declared by the node's TimeSource; QoS overrides by publishers).
_RCLPY_PREFIXES: tuple[str, ...] = ("qos_overrides.",)


def build(cls: type[D], flat: Mapping[str, Any], prefix: str = "") -> D:
    """Construct ``cls`` (recursing into nested dataclass fields) from flat dotted values;
    fields absent from ``flat`` keep their defaults."""
    template = cls()
    kwargs: dict[str, Any] = {}
    for f in fields(template):  # type: ignore[arg-type]  # cls is a dataclass
        name = prefix + f.name
        sub = getattr(template, f.name)
        if is_dataclass(sub):
            kwargs[f.name] = build(type(sub), flat, name + ".")
        elif name in flat:
            kwargs[f.name] = flat[name]
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ParameterError(str(exc)) from exc


def _descriptor(name: str, spec: FieldSpec) -> ParameterDescriptor:
    """The ROS descriptor of one field: description with the unit, read-only, the range
    (closed, as ROS ranges are) and the exact allowed range in ``additional_constraints``."""
    unit = f" [{spec.unit}]" if spec.unit else ""
    descriptor = ParameterDescriptor(name=name, description=spec.description + unit,
                                     read_only=spec.read_only)
    descriptor.additional_constraints = allowed_text(spec)
    if spec.kind == "float" and math.isfinite(spec.low) and (
            math.isfinite(spec.high) or spec.allow_inf):  # [low, inf]: rclpy accepts inf
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    elif spec.kind == "int" and spec.bounded:
        descriptor.integer_range = [
            IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    return descriptor


def parameter_groups(node: Node) -> list["DataclassParameters[Any]"]:
    """Every :class:`DataclassParameters` declared on ``node``, in declaration order."""
    return list(getattr(node, _GROUPS_ATTRIBUTE, ()))


def reject_undeclared(node: Node) -> None:
    """Refuse parameter overrides (``--params-file`` section of this node, ``-p``) that name
    no declared parameter: call once after every declaration of the node.

    rclpy keeps the overrides in ``Node._parameter_overrides`` and silently ignores those
    no declaration asks for, so a misspelt name (``encoder_timout``) would leave the real
    parameter at its default.

    Raises:
        ParameterError: ``unknown parameter 'encoder_timout' (did you mean
            'encoder_timeout'?)``, every unknown name in one line.
    """
    if getattr(node, "_allow_undeclared_parameters", False):
        return
    overrides = getattr(node, "_parameter_overrides", {})
    unknown = [name for name in overrides
               if not node.has_parameter(name) and not name.startswith(_RCLPY_PREFIXES)]
    if not unknown:
        return
    declared = node.list_parameters([], 0).names
    raise ParameterError(f"{node.get_name()}: {unknown_names(unknown, declared)}")


class DataclassParameters(Generic[D]):
    """The ROS parameters of one dataclass on one node, and its current validated value.

    Args:
        node: the node to declare on.
        cls: a frozen dataclass whose ``__post_init__`` validates (all fields defaulted).
        prefix: a name prefix for all parameters ("" for none).
        deferred: accept invalid start-up values (a managed node validates them when it is
            configured, :meth:`validate`); :attr:`value` raises until they are valid.

    Raises:
        ParameterError: the start-up values (defaults + overrides) are invalid (not deferred).
    """

    def __init__(self, node: Node, cls: type[D], prefix: str = "", deferred: bool = False) -> None:
        self._cls = cls
        specs = field_specs(cls)  # the one definition: each field's own FieldSpec
        self._prefix = prefix
        defaults = leaves(cls())
        values: dict[str, Any] = {}
        for name, default in defaults.items():
            full = prefix + name
            declared = node.declare_parameter(full, default, _descriptor(full, specs[name]))
            values[name] = declared.value
        self._values = values
        self._value: D | None = None
        self._invalid = ""  # why the present values are invalid (deferred)
        try:
            self._value = build(cls, values)
        except ParameterError as err:
            if not deferred:
                raise
            self._invalid = str(err)
        self._pending: D | None = None
        self._pending_values: dict[str, Any] | None = None
        node.add_on_set_parameters_callback(self._on_set)
        setattr(node, _GROUPS_ATTRIBUTE, [*parameter_groups(node), self])

    @property
    def value(self) -> D:
        """The current validated value (ParameterError while deferred values are invalid)."""
        if self._value is None:
            raise ParameterError(self._invalid)
        return self._value

    @value.setter
    def value(self, new: D) -> None:
        self._value = new

    def validate(self) -> D:
        """The current value with any pending change taken (a managed node's configure);
        raises :class:`~ptos_servo.errors.ParameterError` while the values are invalid."""
        self.take_pending()
        return self.value

    @property
    def cls(self) -> type[D]:
        """The dataclass whose fields these parameters are."""
        return self._cls

    @property
    def prefix(self) -> str:
        """The prefix of every parameter name ("" for none)."""
        return self._prefix

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        n = len(self._prefix)
        mine = {p.name[n:]: p.value for p in parameters
                if p.name.startswith(self._prefix) and p.name[n:] in self._values}
        if not mine:
            return SetParametersResult(successful=True)
        values = dict(self._pending_values or self._values)
        values.update(mine)
        try:
            candidate = build(self._cls, values)
        except (ParameterError, ValueError) as err:
            return SetParametersResult(successful=False, reason=str(err))
        self._pending, self._pending_values = candidate, values
        return SetParametersResult(successful=True)

    def take_pending(self) -> D | None:
        """The accepted new value if one is waiting (it becomes :attr:`value`), else None."""
        new = self._pending
        if new is not None:
            self.value, self._values = new, self._pending_values or self._values
            self._pending = self._pending_values = None
        return new
