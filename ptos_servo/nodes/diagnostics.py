"""``/diagnostics`` of a node and the QoS-overridable entities of the loop (wiring only).

:class:`DiagnosticsPublisher` publishes a ``diagnostic_msgs/DiagnosticArray`` on the
absolute topic ``/diagnostics`` (where ``diagnostic_aggregator``, ``rqt_robot_monitor`` and
``ros2 topic echo /diagnostics`` look) once a second of wall time (a steady-clock timer: a
lockstep node's simulated clock runs at any pace), with one status made by a callable --
the pure :func:`ptos_servo.diagnostics.drive_status` / :func:`~ptos_servo.diagnostics.simulator_status`.

:func:`overridable` is the ``QoSOverridingOptions`` every loop topic is created with, so a
parameter ``qos_overrides./<topic>.<publisher|subscription>.<history|depth|reliability>``
(``--ros-args -p``, or a parameter file) changes it before the entity is created.
:func:`overridden_qos` applies those parameters, declared on ``node``, to an entity that
lives on another node (the controller's set-point inbox).
"""

from __future__ import annotations

from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.qos_overriding_options import QoSOverridingOptions, _declare_qos_parameters
from rclpy.subscription import Subscription

from ptos_servo.diagnostics import WINDOW, Status

#: The topic of every node's diagnostics (absolute, the ROS convention).
DIAGNOSTICS_TOPIC = "/diagnostics"


def overridable() -> QoSOverridingOptions:
    """History, depth and reliability overridable by ``qos_overrides.<topic>...`` parameters."""
    return QoSOverridingOptions.with_default_policies()


def overridden_qos(node: Node, topic: str, depth: int) -> QoSProfile:
    """The QoS of a subscription on ``topic`` (resolved on ``node``) with ``node``'s
    ``qos_overrides./<topic>.subscription.*`` parameters applied (declared here, read-only),
    for a subscription created on another node (rclpy's own declaration, as
    ``create_subscription`` makes it)."""
    qos = QoSProfile(depth=depth)
    _declare_qos_parameters(Subscription, node, node.resolve_topic_name(topic), qos, overridable())
    return qos


class DiagnosticsPublisher:
    """One status on ``/diagnostics`` every ``period`` seconds of wall time.

    Args:
        node: the node publishing.
        name: the status name (the node's fully qualified name and what it is).
        hardware_id: the device (the encoder joint, the simulated axis).
        status: makes the status at each publication.
        period: [s].
    """

    def __init__(self, node: Node, name: str, hardware_id: str, status: Callable[[], Status],
                 period: float = WINDOW) -> None:
        self._node = node
        self._name, self._hardware_id, self._status = name, hardware_id, status
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._timer = node.create_timer(period, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish(self) -> None:
        """Publish the status now."""
        status = self._status()
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [DiagnosticStatus(
            level=bytes([status.level]), name=self._name, message=status.message,
            hardware_id=self._hardware_id,
            values=[KeyValue(key=k, value=v) for k, v in status.values])]
        self._pub.publish(msg)
