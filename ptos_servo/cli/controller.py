"""``ptos controller``: the 500 Hz robust PTOS controller node (also ``ros2 run ptos_servo controller``)."""

from __future__ import annotations

from ptos_servo.cli.nodecommand import register_node


def register(subparsers) -> None:
    register_node(subparsers, "controller", "run the robust PTOS controller node",
                  "ptos_servo.nodes.controller:ControllerNode")


def main() -> int:
    """Console-script entry point ``controller`` (``ros2 run ptos_servo controller``): ``ptos controller ARGS...``."""
    from ptos_servo.cli.main import program

    return program(["controller"])
