"""A test-side node that watches the loop's topics and talks to the nodes (helper, not a test).

Every wait is bounded: :meth:`Probe.spin_until` raises AssertionError at its deadline.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
PTOS_CONFIG = REPO / "config" / "ptos_paper.yaml"
PMSM_CONFIG = REPO / "config" / "pmsm_60cb020c.yaml"
CONFIG_ARGS = ["--config", str(PTOS_CONFIG), "--config", str(PMSM_CONFIG)]
#: controller parameters of realtime tests not about the encoder timeout or the following
#: error: a realtime loop of Python processes on this loaded 2-core machine stalls past the
#: default 20 ms now and then (100-500 ms seen at a load of 20), and the timeout or the
#: following error such a stall causes latches (issue 11)
SLACK = ("encoder_timeout:=0.5", "following_error_window:=.inf")


def ptos_node_argv(name: str, *params: str) -> list[str]:
    """argv of ``ptos NAME --config ... --ros-args -p P ...``."""
    ros = [w for p in params for w in ("-p", p)]
    return [sys.executable, "-m", "ptos_servo.cli.main", name, *CONFIG_ARGS, "--ros-args", *ros]


@pytest.fixture
def probe(ros_context):
    """A :class:`Probe` on the test's context, closed afterwards (import it into a test)."""
    p = Probe(ros_context)
    yield p
    p.close()


class Probe:
    """Subscribes controller_state, iq_command, encoder, motor_state; publishes set-points."""

    def __init__(self, context) -> None:
        import rclpy
        from ptos_msgs.msg import ControllerState, CurrentCommand, MotorState
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        self.node = rclpy.create_node("probe", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.states: list = []
        self.commands: list = []
        self.encoders: list = []
        self.motor: list = []
        for kind, topic, store in ((ControllerState, "controller_state", self.states),
                                   (CurrentCommand, "iq_command", self.commands),
                                   (JointState, "encoder", self.encoders),
                                   (MotorState, "motor_state", self.motor)):
            self.node.create_subscription(
                kind, topic, lambda msg, s=store: s.append((time.monotonic(), msg)), 1000)
        self.setpoint_pub = self.node.create_publisher(Float64, "setpoint", 10)
        self._encoder_pub = None  # created on demand: a second encoder source is a fault
        self._float = Float64

    @property
    def encoder_pub(self):
        """A publisher on ``encoder`` (the probe as the encoder; created at first use)."""
        if self._encoder_pub is None:
            from sensor_msgs.msg import JointState

            self._encoder_pub = self.node.create_publisher(JointState, "encoder", 10)
        return self._encoder_pub

    def drop_encoder_pub(self) -> None:
        """Stop being an encoder source."""
        if self._encoder_pub is not None:
            self.node.destroy_publisher(self._encoder_pub)
            self._encoder_pub = None

    def reset_fault(self, node_name: str = "controller"):
        """Call /<node>/reset_fault (std_srvs/Trigger); return the response."""
        from std_srvs.srv import Trigger

        client = self.node.create_client(Trigger, f"/{node_name}/reset_fault")
        self.spin_until(client.service_is_ready, 20.0, f"/{node_name}/reset_fault")
        future = client.call_async(Trigger.Request())
        self.spin_until(future.done, 10.0, "the reset_fault response")
        self.node.destroy_client(client)
        return future.result()

    def spin_until(self, condition: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.005)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)

    def publish_setpoint(self, r: float) -> None:
        self.spin_until(lambda: self.setpoint_pub.get_subscription_count() > 0, 20.0,
                        "the controller's setpoint subscription")
        self.setpoint_pub.publish(self._float(data=float(r)))

    def set_parameters(self, node_name: str, **values):
        """Call /<node>/set_parameters; return the list of SetParametersResult."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client = self.node.create_client(SetParameters, f"/{node_name}/set_parameters")
        self.spin_until(client.service_is_ready, 20.0, f"/{node_name}/set_parameters")
        request = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        future = client.call_async(request)
        self.spin_until(future.done, 10.0, "the set_parameters response")
        self.node.destroy_client(client)
        return future.result().results

    def reset_until_accepted(self, timeout: float = 10.0, node_name: str = "controller"):
        """Call reset_fault until it is accepted (the cause may persist for a moment, e.g.
        the samples of a loaded realtime loop); return the last response."""
        deadline = time.monotonic() + timeout
        while not (response := self.reset_fault(node_name)).success and time.monotonic() < deadline:
            self.spin_for(0.05)
        return response

    def wait_holding(self, since: int = 0, timeout: float = 60.0) -> None:
        """Until 20 samples of HOLD (the drive's start: holding the first sample's position).
        A fault latched by a stall of this loaded machine before that is reset (the tests'
        subject comes after), bounded."""
        deadline = time.monotonic() + timeout
        while sum(m.mode == 3 for _, m in self.states[since:]) <= 20:
            assert time.monotonic() < deadline, "timed out waiting for the controller to hold"
            if self.states and self.states[-1][1].mode == 4 and self.states[-1][1].fault_bits != 128:
                self.reset_until_accepted()
                since = len(self.states)
            self.spin_for(0.05)

    def state_arrays(self, since: int = 0) -> dict[str, np.ndarray]:
        """controller_state received (from index ``since``) as arrays; t from the stamps."""
        msgs = [m for _, m in self.states[since:]]
        return {
            "t": np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs]),
            "r": np.array([m.setpoint for m in msgs]),
            "y": np.array([m.position for m in msgs]),
            "u": np.array([m.u_applied for m in msgs]),
            "mode": np.array([m.mode for m in msgs]),
            "bits": np.array([m.fault_bits for m in msgs]),
        }

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
