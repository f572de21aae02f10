"""``ptos run --axes N``: N namespaced loops ``/axis1`` ... ``/axisN`` in one run.

Each axis is the single-axis loop of :func:`ptos_servo.cli.loop.loop_commands` -- its own
controller, simulator and (with ``--setpoints``) set-point driver -- started in the namespace
``/axisK`` (``--ros-args -r __ns:=/axisK``), so its topics are ``/axisK/setpoint``,
``/axisK/encoder``, ... and its services ``/axisK/controller/...``. The parameter files apply
unchanged: they are keyed ``/**/controller:`` and ``/**/simulator:`` (any namespace).
``/diagnostics`` stays one topic for all (each status is named by its node, e.g.
``/axis2/controller: servo drive``). One recorder records every axis's topics in one bag.

Set-points: ``--setpoints ARGS`` once drives every axis with the same schedule; given N times,
the K-th drives axis K. The run ends when every axis's driver has finished.

**Clock.** A lockstep simulator publishes simulated time on ``/clock`` and steps with its own
controller's answers; two of them on one ``/clock`` would interleave two unrelated times for
every ``use_sim_time`` node. So in lockstep every node of an axis has ``/clock`` remapped to
``<ns>/clock`` (``-r /clock:=/axisK/clock``): each axis is a lockstep loop of its own on its
own simulated time -- deterministic per axis, exactly as a single-axis run -- and the axes are
not synchronised with one another (a recorded bag holds each axis's stamps on its own time
base; :mod:`ptos_servo.analysis.axes` analyses each axis on its own). Realtime axes all run
on the wall clock and need no remapping.
"""

from __future__ import annotations

import argparse

from ptos_servo.cli.loop import RECORD_TOPICS, expect_words, loop_commands, recorded_counts
from ptos_servo.errors import UserError

#: Largest --axes accepted (each axis is three Python processes).
MAX_AXES = 64


def axis_namespaces(count: int) -> list[str]:
    """``/axis1`` ... ``/axisN``."""
    if not 1 <= count <= MAX_AXES:
        raise UserError(f"--axes {count}: must be 1 ... {MAX_AXES}")
    return [f"/axis{k}" for k in range(1, count + 1)]


def namespace_arguments(namespace: str, lockstep: bool) -> list[str]:
    """ROS arguments that put a node into ``namespace``; in lockstep also its ``/clock``
    onto ``<namespace>/clock`` (see the module docstring)."""
    words = ["-r", f"__ns:={namespace}"]
    if lockstep:
        words += ["-r", f"/clock:={namespace}/clock"]
    return words


def in_namespace(argv: list[str], namespace: str, lockstep: bool) -> list[str]:
    """``ptos`` arguments ``argv`` of a node run in ``namespace`` (ROS arguments appended)."""
    ros = [] if "--ros-args" in argv else ["--ros-args"]
    return [*argv, *ros, *namespace_arguments(namespace, lockstep)]


def axis_setpoints(setpoints: list[str] | None, count: int) -> list[str | None]:
    """The set-point words of each of ``count`` axes: none, one for all, or one each."""
    if not setpoints:
        return [None] * count
    if len(setpoints) not in (1, count):
        raise UserError(f"--setpoints given {len(setpoints)} times for --axes {count}: "
                        "give it once (every axis) or once per axis")
    chosen: list[str | None] = list(setpoints) if len(setpoints) == count else [setpoints[0]] * count
    return chosen


def axes_commands(args: argparse.Namespace, files: list[str]) -> list[tuple[str, list[str]]]:
    """(name, ptos arguments) of every process of a multi-axis run, in start order: the
    recorder (``--record``: every axis's topics), then each axis's loop, named
    ``axisK.<role>`` (its log file with ``--log-dir``: ``axisK.<role>.log``)."""
    if args.replay_setpoints is not None:
        raise UserError("--replay-setpoints: not with --axes (use `ptos replay --remap` per axis)")
    namespaces = axis_namespaces(args.axes)
    lockstep = args.mode == "lockstep"
    recording = args.record is not None
    out: list[tuple[str, list[str]]] = []
    schedules = axis_setpoints(args.setpoints, len(namespaces))
    if recording:
        topics = [f"{ns}/{topic}" for ns in namespaces for topic in RECORD_TOPICS]
        expect = {f"{ns}/{topic}": n for ns, words in zip(namespaces, schedules)
                  for topic, n in recorded_counts(args, files, words).items()}
        out.append(("recorder", ["record", str(args.record), "--topics", *topics,
                                 *expect_words(expect)]))
    for namespace, words in zip(namespaces, schedules):
        for role, argv in loop_commands(args, files, words, recording):
            out.append((f"{namespace[1:]}.{role}", in_namespace(argv, namespace, lockstep)))
    return out
