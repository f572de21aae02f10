"""``ptos controller``: the 500 Hz robust PTOS controller node (also ``ros2 run ptos_servo controller``)."""

from __future__ import annotations

from ptos_servo.cli.nodecommand import entry, register_node


def register(subparsers) -> None:
    register_node(subparsers, "controller", "run the robust PTOS controller node",
                  "ptos_servo.nodes.controller:ControllerNode")


def main() -> int:
    return entry("controller")
