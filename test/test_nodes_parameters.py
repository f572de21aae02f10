"""Dataclass-backed ROS parameters (in-process nodes), and start-up errors through `ptos`
(called in process)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from ptos_servo.paramdoc import NODE_PARAMETERS, allowed_text
from ptos_servo.validation import field_specs

pytestmark = pytest.mark.ros

#: The nodes whose parameters are all dataclass fields: (node name, "module:Class").
NODES = {"controller": "ptos_servo.nodes.controller:ControllerNode",
         "simulator": "ptos_servo.nodes.simulator:SimulatorNode"}


@pytest.fixture
def node(ros_context):
    import rclpy
    from rclpy.parameter import Parameter

    from ptos_servo.core.params import PtosParams
    from ptos_servo.nodes.parameters import DataclassParameters
    from ptos_sim.params import PmsmConfig

    n = rclpy.create_node("params_test", context=ros_context, parameter_overrides=[
        Parameter("zeta", value=0.7), Parameter("motor.k_t", value=0.5)])
    n.ptos = DataclassParameters(n, PtosParams)
    n.pmsm = DataclassParameters(n, PmsmConfig)
    yield n
    n.destroy_node()


def test_declared_from_the_dataclass_with_overrides_and_descriptors(node) -> None:
    assert node.ptos.value.zeta == 0.7 and node.ptos.value.v_max == math.inf
    assert node.pmsm.value.motor.k_t == 0.5  # nested field from a dotted name
    d = node.describe_parameter("b")
    assert "[rad/(s^2 A)]" in d.description
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (0.0, 1e6)
    assert d.additional_constraints == "(0, 1e6]"  # the open bound the range cannot say
    assert node.describe_parameter("T").read_only
    assert node.describe_parameter("encoder.counts_per_rev").integer_range[0].to_value == 2**31
    assert not node.describe_parameter("load_torque").read_only
    v_max = node.describe_parameter("v_max").floating_point_range[0]
    assert (v_max.from_value, v_max.to_value) == (0.0, math.inf)  # .inf: no speed limit


def test_updates_validated_by_the_dataclass_and_applied_only_when_taken(node) -> None:
    from rclpy.parameter import Parameter

    [bad] = node.set_parameters([Parameter("omega_o", value=400.0)])  # > 2 pi / (10 T)
    assert not bad.successful and "omega_o" in bad.reason
    [ro] = node.set_parameters([Parameter("T", value=0.001)])
    assert not ro.successful
    # the two changes of one request are checked together
    ok = node.set_parameters_atomically([Parameter("zeta", value=0.9), Parameter("y_l", value=1.0)])
    assert ok.successful
    assert node.ptos.value.zeta == 0.7, "not applied before the node takes it"
    taken = node.ptos.take_pending()
    assert (taken.zeta, taken.y_l) == (0.9, 1.0) and node.ptos.value is taken
    assert node.ptos.take_pending() is None
    [load] = node.set_parameters([Parameter("load_torque", value=0.24)])
    assert load.successful and node.pmsm.take_pending().load_torque == 0.24


def test_u_max_is_bounded_by_the_read_only_current_limit_at_run_time(node) -> None:
    from rclpy.parameter import Parameter

    [over] = node.set_parameters([Parameter("u_max", value=3.0)])  # > current_limit 2.7 A
    assert not over.successful and "current_limit" in over.reason and "2.7" in over.reason
    [hundred] = node.set_parameters([Parameter("u_max", value=100.0)])
    assert not hundred.successful
    [limit] = node.set_parameters([Parameter("current_limit", value=200.0)])
    assert not limit.successful and "read-only" in limit.reason
    [at_limit] = node.set_parameters([Parameter("u_max", value=2.7)])
    assert at_limit.successful and node.ptos.take_pending().u_max == 2.7


# --- every parameter of the controller and simulator nodes, generically ------------------

def _make(name: str, context):
    import importlib

    module, cls = NODES[name].split(":")
    return getattr(importlib.import_module(module), cls)(context=context)


@pytest.mark.parametrize("name", list(NODES))
def test_every_parameter_belongs_to_a_listed_dataclass(name, ros_context) -> None:
    from ptos_servo.nodes.parameters import parameter_groups

    n = _make(name, ros_context)
    try:
        groups = parameter_groups(n)
        assert tuple(g.cls for g in groups) == NODE_PARAMETERS[name], \
            "the node's parameter dataclasses must be listed in paramdoc.NODE_PARAMETERS"
        from_dataclasses = {g.prefix + f for g in groups for f in _leaf_names(g.cls)}
        declared = set(n.list_parameters([], 0).names) - _rclpy_parameters(ros_context)
        # rclpy's own QoS-override parameters of the loop topics: test_nodes_ros_system
        assert {d for d in declared if not d.startswith("qos_overrides.")} == from_dataclasses
    finally:
        n.destroy_node()


def _rclpy_parameters(context) -> set[str]:
    """What rclpy declares on every node (use_sim_time, start_type_description_service)."""
    import rclpy

    bare = rclpy.create_node("bare", context=context)
    try:
        return set(bare.list_parameters([], 0).names)
    finally:
        bare.destroy_node()


def _leaf_names(cls: type) -> list[str]:
    from ptos_servo.validation import leaves

    return list(leaves(cls()))


@pytest.mark.parametrize("name, cls", [(n, c) for n, classes in NODE_PARAMETERS.items()
                                       for c in classes], ids=lambda x: getattr(x, "__name__", x))
def test_descriptors_are_the_dataclass_definitions(name, cls, ros_context) -> None:
    """Range, unit, read-only and allowed values of every ROS parameter of the node are
    exactly its dataclass field's FieldSpec (fields added later are covered too)."""
    from rcl_interfaces.msg import ParameterType

    from ptos_servo.nodes.parameters import parameter_groups

    n = _make(name, ros_context)
    try:
        [group] = [g for g in parameter_groups(n) if g.cls is cls]
        specs = field_specs(cls)
        assert specs, cls
        types = {"float": ParameterType.PARAMETER_DOUBLE, "int": ParameterType.PARAMETER_INTEGER,
                 "bool": ParameterType.PARAMETER_BOOL, "str": ParameterType.PARAMETER_STRING}
        for field, spec in specs.items():
            d = n.describe_parameter(group.prefix + field)
            where = f"{name}: {group.prefix}{field}"
            assert d.type == types[spec.kind], where
            assert d.read_only == spec.read_only, where
            assert d.description.startswith(spec.description), where
            assert d.description.endswith(f" [{spec.unit}]") if spec.unit else \
                not d.description.endswith("]"), where
            assert d.additional_constraints == allowed_text(spec), where
            if spec.kind in ("float", "int"):  # a finite range (inf only where it is a value)
                assert math.isfinite(spec.low) and (math.isfinite(spec.high) or spec.allow_inf), where
            ranges = [(r.from_value, r.to_value) for r in d.floating_point_range]
            integer_ranges = [(r.from_value, r.to_value) for r in d.integer_range]
            assert ranges == ([(spec.low, spec.high)] if spec.kind == "float" else []), where
            assert integer_ranges == ([(spec.low, spec.high)] if spec.kind == "int" else []), where
    finally:
        n.destroy_node()


# --- start-up errors through the `ptos` command (in process: ptos_servo.cli.main.main) ----

@pytest.fixture
def ptos(capfd):
    """``ptos WORDS`` in this process: (exit status, stderr); fd-level capture, as rcl
    writes some lines itself."""
    from ptos_servo.cli.main import main

    def run(*words: str) -> tuple[int, str]:
        status = main(list(words))
        return status, capfd.readouterr().err

    return run


def _one_line_error(result: tuple[int, str], *fragments: str) -> None:
    status, stderr = result
    assert status == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ptos: error:"), stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


@pytest.mark.parametrize("node,override,names", [
    ("controller", "alpha:=1.5", "alpha"),        # outside the descriptor's range
    ("controller", "omega_o:=1000.0", "omega_o"),  # the dataclass's own check (T-dependent)
    ("controller", "u_max:=3.0", "current_limit"),  # u_max <= current_limit (2.7 A)
    ("simulator", "plant:=foo", "plant"),
])
def test_invalid_start_up_parameter_is_a_one_line_error(ptos, node, override, names) -> None:
    _one_line_error(ptos(node, "--ros-args", "-p", override), names)


@pytest.mark.parametrize("command", [["controller"], ["simulator"], ["run", "--duration", "30"]])
def test_malformed_parameter_file_is_a_one_line_error(ptos, command, tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller:\n  ros__parameters:\n    zeta: 0.8\n   y_l: 1.2\n")  # indentation
    _one_line_error(ptos(*command, "--config", str(bad)), str(bad), "line 4")


def test_ros_arguments_rcl_cannot_parse_are_an_error_not_a_traceback(ptos) -> None:
    status, stderr = ptos("controller", "--ros-args", "-p", "zeta:=[1,a")
    assert status == 2, stderr
    last = stderr.strip().splitlines()[-1]  # rcl logs its own line before
    assert last.startswith("ptos: error:") and "zeta:=[1,a" in last and "Traceback" not in stderr


@pytest.mark.parametrize("node, words, unknown, near", [
    ("controller", ["--config", "{file}"], "encoder_timout", "encoder_timeout"),
    ("controller", ["--ros-args", "-p", "omega_0:=100.0"], "omega_0", "omega_o"),
    ("simulator", ["--config", "{file}"], "motor.k_tt", "motor.k_t"),
])
def test_undeclared_parameter_names_the_nearest_declared_one(ptos, node, words, unknown, near,
                                                             tmp_path: Path) -> None:
    file = tmp_path / "params.yaml"
    head, _, leaf = unknown.rpartition(".")
    body = f"    {leaf}: 0.1\n" if not head else f"    {head}:\n      {leaf}: 0.1\n"
    file.write_text(f"{node}:\n  ros__parameters:\n{body}")
    result = ptos(node, *[w.format(file=file) for w in words])
    _one_line_error(result, f"unknown parameter '{unknown}' (did you mean '{near}'?)")
