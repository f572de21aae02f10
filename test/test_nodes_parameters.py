"""Dataclass-backed ROS parameters (in-process node, no other processes)."""

from __future__ import annotations

import math

import pytest

pytestmark = pytest.mark.ros


@pytest.fixture
def node(ros_context):
    import rclpy

    from ptos_servo.nodes.controller import PTOS_SPECS
    from ptos_servo.nodes.parameters import DataclassParameters
    from ptos_servo.core.params import PtosParams
    from ptos_sim.params import PmsmConfig
    from ptos_servo.nodes.simulator import PMSM_SPECS
    from rclpy.parameter import Parameter

    n = rclpy.create_node("params_test", context=ros_context, parameter_overrides=[
        Parameter("zeta", value=0.7), Parameter("motor.k_t", value=0.5)])
    n.ptos = DataclassParameters(n, PtosParams, PTOS_SPECS)
    n.pmsm = DataclassParameters(n, PmsmConfig, PMSM_SPECS)
    yield n
    n.destroy_node()


def test_declared_from_the_dataclass_with_overrides_and_descriptors(node) -> None:
    assert node.ptos.value.zeta == 0.7 and node.ptos.value.v_max == math.inf
    assert node.pmsm.value.motor.k_t == 0.5  # nested field from a dotted name
    d = node.describe_parameter("b")
    assert "[rad/(s^2 A)]" in d.description
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (1.0, 1e6)
    assert node.describe_parameter("T").read_only
    assert node.describe_parameter("encoder.counts_per_rev").integer_range[0].to_value == 2**31
    assert not node.describe_parameter("load_torque").read_only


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


@pytest.mark.parametrize("node,override,names", [
    ("controller", "alpha:=1.5", "alpha"),        # outside the descriptor's range
    ("controller", "omega_o:=1000.0", "omega_o"),  # the dataclass's own check (T-dependent)
    ("simulator", "plant:=foo", "plant"),
])
def test_invalid_start_up_parameter_is_a_one_line_error(node, override, names) -> None:
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-m", "ptos_servo.cli.main", node, "--ros-args",
                             "-p", override], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ptos: error:") and names in lines[0]
