"""What ``ptos controller`` and ``ptos simulator`` share: one parser shape, one runner.

``ptos NODE [--config FILE ...] [--executor events|single] [--ros-args ...]`` runs the node
until Ctrl-C/SIGTERM. ``--config`` files are passed to rclpy as ``--params-file`` (each
node reads its own ``<node>: ros__parameters:`` section); everything after ``--ros-args``
goes to rclpy as is, so ``ros2 run ptos_servo controller --ros-args -p zeta:=0.7`` works.

Each ``--config`` file is parsed with PyYAML first (:func:`check_parameter_files`): a
malformed file is a one-line ``ptos: error: ...`` (exit 2) naming the file, line and
column, where rclpy would end in a traceback. A name in the node's section (or a ``-p``)
that the node does not declare is refused by the node itself
(:func:`~ptos_servo.nodes.parameters.reject_undeclared`).
"""

from __future__ import annotations

import argparse
import importlib
import re
from pathlib import Path
from typing import Sequence

from ptos_servo.nodes.runtime import DEFAULT_EXECUTOR, EXECUTORS


#: How rclpy.init reports ROS arguments rcl cannot parse (RCLError).
RCL_INIT_FAILED = "failed to initialize rcl:"


def check_parameter_files(paths: Sequence[Path]) -> None:
    """Raise :class:`~ptos_servo.errors.ParameterError` (one line) for the first parameter
    file that is missing, unreadable, malformed YAML or not ``<node>: ros__parameters:``."""
    from ptos_servo.errors import ParameterError
    from ptos_servo.paramfile import load_parameter_file

    for path in paths:
        if not Path(path).is_file():
            raise ParameterError(f"parameter file not found: {path}")
        load_parameter_file(path)


def node_ros_args(config: Sequence[Path] | None, ros_args: Sequence[str]) -> list[str]:
    """rclpy arguments (after ``--ros-args``) for the parameter files and extra ROS args;
    the files are checked first (:func:`check_parameter_files`)."""
    check_parameter_files(config or ())
    out: list[str] = []
    for path in config or ():
        out += ["--params-file", str(path)]
    return out + list(ros_args)


def register_node(subparsers: argparse._SubParsersAction, name: str, help_text: str,
                  node_class: str) -> None:
    """Add the subcommand ``name`` that spins ``node_class`` ("module:Class")."""
    parser = subparsers.add_parser(
        name, help=help_text, description=f"{help_text}. Arguments after --ros-args go to rclpy.")
    parser.add_argument("--config", action="append", type=Path, metavar="FILE",
                        help="ROS 2 parameter file (repeatable)")
    parser.add_argument("--executor", choices=EXECUTORS, default=DEFAULT_EXECUTOR,
                        help="rclpy executor: the EventsExecutor (default; events in arrival "
                             "order, about half the CPU and latency) or SingleThreadedExecutor")
    parser.set_defaults(handler=lambda args: _run(node_class, args))


def _run(node_class: str, args: argparse.Namespace) -> int:
    from rclpy.impl.implementation_singleton import rclpy_implementation

    from ptos_servo.errors import ParameterError
    from ptos_servo.nodes.runtime import spin_node

    module, cls = node_class.split(":")
    factory = getattr(importlib.import_module(module), cls)
    try:
        return spin_node(factory, node_ros_args(args.config, args.ros_args), args.executor)
    except rclpy_implementation.RCLError as exc:
        message = " ".join(str(exc).split())
        if not message.startswith(RCL_INIT_FAILED):
            raise
        # rclpy.init refused the ROS arguments (a -p rule, a parameter file rcl cannot take)
        raise ParameterError(re.sub(r", at \S+:\d+", "", message)) from None

