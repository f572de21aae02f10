"""``ptos simulator``: the PMSM / double-integrator simulator node (also ``ros2 run ptos_servo simulator``)."""

from __future__ import annotations

from ptos_servo.cli.nodecommand import register_node


def register(subparsers) -> None:
    register_node(subparsers, "simulator", "run the motor simulator node (realtime or lockstep)",
                  "ptos_servo.nodes.simulator:SimulatorNode")


def main() -> int:
    """Console-script entry point ``simulator`` (``ros2 run ptos_servo simulator``): ``ptos simulator ARGS...``."""
    from ptos_servo.cli.main import program

    return program(["simulator"])
