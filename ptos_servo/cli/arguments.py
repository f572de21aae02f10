"""Option types several subcommands share (parsing only)."""

from __future__ import annotations

import argparse

from ptos_sim.stepping import PLANTS

#: The plant names, canonical spelling (the simulator node's ``plant`` parameter values).
PLANT_CHOICES: tuple[str, ...] = PLANTS


def plant_argument(text: str) -> str:
    """``--plant`` value in its canonical spelling: ``double-integrator`` is accepted for
    ``double_integrator`` (argparse then checks it against :data:`PLANT_CHOICES`)."""
    return text.strip().replace("-", "_")


def topic_count(word: str) -> tuple[str, int]:
    """``TOPIC=N`` -> (TOPIC, N) with N >= 1."""
    topic, _, count = word.rpartition("=")
    if not topic or not count.isdigit() or int(count) < 1:
        raise argparse.ArgumentTypeError(f"{word!r} is not TOPIC=N with N >= 1")
    return topic, int(count)


def add_start_gate(parser: argparse.ArgumentParser, *, subscribers_help: str,
                   controller_help: str, wait_help: str) -> None:
    """Declare the start gate ``--wait-subscribers TOPIC=N...``, ``--wait-controller`` and its
    bound ``--wait S`` (default 30 s) of a publishing command (``ptos setpoint``, ``ptos
    replay``); the help texts are the command's, since what each waits for differs."""
    parser.add_argument("--wait-subscribers", nargs="+", type=topic_count, default=[],
                        metavar="TOPIC=N", help=subscribers_help)
    parser.add_argument("--wait-controller", action="store_true", help=controller_help)
    parser.add_argument("--wait", type=float, default=30.0, metavar="S", help=wait_help)
