"""Entry point of the ``ptos`` command and of the ``ros2 run ptos_servo <node>`` executables.

Each subcommand lives in its own module of :mod:`ptos_servo.cli` and exposes
``register(subparsers) -> None``, which adds its parser and sets ``handler`` to a function
``(argparse.Namespace) -> int``. Modules import their heavy dependencies (numpy, rclpy)
inside the handler, so ``ptos --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from typing import Any, Sequence

from ptos_servo import __version__
from ptos_servo.errors import BagWarning, PtosError
from ptos_servo.processes import die_with_parent
from ptos_servo.workspace import ensure_environment

#: Subcommand modules, in the order ``ptos --help`` lists them.
SUBCOMMANDS: tuple[str, ...] = (
    "offline", "controller", "axes_controller", "canopen", "canopen_drive", "simulator", "setpoint",
    "move", "run", "record", "replay", "bag", "analyze", "demo", "tune", "robustness", "design",
    "identify", "lifecycle",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ptos",
        description="Robust PTOS servo positioning (Cheng & Hu, 2014) on ROS 2 Jazzy.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(title="commands", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"ptos_servo.cli.{name}").register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ptos ARGV`` (default: the process's arguments) in this process; return the exit
    status. Called as a function it changes nothing about the process: no re-execution, no
    parent-death signal (that is :func:`program`'s, the console-script entry point)."""
    parser = build_parser()
    words = sys.argv[1:] if argv is None else list(argv)
    # ROS arguments (``--ros-args -p name:=value ...``) go to rclpy untouched
    split = words.index("--ros-args") if "--ros-args" in words else len(words)
    args = parser.parse_args(words[:split])
    args.ros_args = words[split + 1:]
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 0
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warning(warnings.showwarning)
            return int(handler(args) or 0)
    except PtosError as exc:  # UserError included
        print(f"ptos: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def _one_line_warning(show: Any) -> Any:
    """``warnings.showwarning`` that prints a lost part of a bag (BagWarning) as one line,
    ``ptos: warning: ...``, and leaves every other warning to ``show``."""
    def showwarning(message: Warning | str, category: type[Warning], filename: str,
                    lineno: int, file: Any = None, line: str | None = None) -> None:
        if issubclass(category, BagWarning):
            print(f"ptos: warning: {message}", file=sys.stderr if file is None else file)
        else:
            show(message, category, filename, lineno, file, line)

    return showwarning


def program(command: Sequence[str] = ()) -> int:
    """The console-script entry point (``ptos``; ``controller`` / ``simulator`` with
    ``command`` = their subcommand) and ``python -m ptos_servo.cli.main``: ``ptos COMMAND
    ARGS...`` with the process's arguments.

    First a child of a :class:`~ptos_servo.processes.ProcessGroup` arms its parent-death
    signal (:func:`~ptos_servo.processes.die_with_parent`), and the process re-executes
    itself once with the workspace's paths when ``ptos_msgs`` is not importable
    (:func:`~ptos_servo.workspace.ensure_environment`).
    """
    die_with_parent()
    ensure_environment()
    return main([*command, *sys.argv[1:]])


if __name__ == "__main__":
    raise SystemExit(program())
