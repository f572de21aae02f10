"""``ptos axes-controller``: one controller process serving every joint of one encoder JointState."""

from __future__ import annotations

from ptos_servo.cli.nodecommand import register_node


def register(subparsers) -> None:
    register_node(subparsers, "axes-controller",
                  "run one PTOS controller process for every joint of a bus (joint_names)",
                  "ptos_servo.nodes.axes_controller:AxesControllerNode")
