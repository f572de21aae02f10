"""``ptos canopen``: the CANopen master node of CiA 402 drives (also ``ros2 run ptos_servo canopen_master``)."""

from __future__ import annotations

from ptos_servo.cli.nodecommand import register_node


def register(subparsers) -> None:
    register_node(subparsers, "canopen", "run the CANopen master node (CiA 402 drives in CST mode; "
                  "emulated drives with -p emulate:=true -p can_interface:=virtual)",
                  "ptos_servo.nodes.canopen_master:CanopenMasterNode")


def main() -> int:
    """Console-script entry point ``canopen_master``: ``ptos canopen ARGS...``."""
    from ptos_servo.cli.main import program

    return program(["canopen"])
