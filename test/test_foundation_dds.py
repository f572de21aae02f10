"""A ptos_msgs message crosses between two separate processes over DDS (isolated domain)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.ros

PUBLISHER = textwrap.dedent(
    """
    import rclpy
    from ptos_msgs.msg import CurrentCommand
    rclpy.init()
    node = rclpy.create_node("dds_test_publisher")
    pub = node.create_publisher(CurrentCommand, "iq_command", 10)
    msg = CurrentCommand(iq=1.25, id=-0.5)
    msg.header.stamp.sec = 7
    def tick():
        pub.publish(msg)
    node.create_timer(0.02, tick)
    rclpy.spin(node)
    """
)

SUBSCRIBER = textwrap.dedent(
    """
    import sys
    import rclpy
    from ptos_msgs.msg import CurrentCommand
    rclpy.init()
    node = rclpy.create_node("dds_test_subscriber")
    got = []
    node.create_subscription(CurrentCommand, "iq_command", got.append, 10)
    deadline = node.get_clock().now().nanoseconds + 20_000_000_000
    while not got and node.get_clock().now().nanoseconds < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    if not got:
        sys.exit(3)
    m = got[0]
    print(f"{m.iq} {m.id} {m.header.stamp.sec}")
    """
)


def test_current_command_crosses_processes(processes) -> None:
    processes.start("publisher", [sys.executable, "-c", PUBLISHER])
    result = subprocess.run([sys.executable, "-c", SUBSCRIBER], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["1.25", "-0.5", "7"]


def test_other_domain_does_not_see_our_messages(processes) -> None:
    """Isolation: a subscriber on another domain receives nothing from ours."""
    import os

    processes.start("publisher", [sys.executable, "-c", PUBLISHER])
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str((int(os.environ["ROS_DOMAIN_ID"]) + 50) % 100 + 101)
    quick = SUBSCRIBER.replace("20_000_000_000", "2_000_000_000")
    result = subprocess.run([sys.executable, "-c", quick], capture_output=True, text=True,
                            timeout=60, env=env)
    assert result.returncode == 3, result.stdout
