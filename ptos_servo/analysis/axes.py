"""The axes of a recorded run: which namespaces of a bag hold a loop (no rclpy).

A multi-axis run (``ptos run --axes N --record OUT``) records every axis's topics in one bag
under its namespace: ``/axis1/controller_state``, ``/axis2/controller_state``, ... An axis is
the namespace of a topic named like the controller topic asked for (default
``controller_state``); the root namespace (``/controller_state``, a single-axis run) is the
axis ``""``. :func:`axis_topics` then names that axis's topics: a relative topic name of
:class:`~ptos_servo.analysis.run_data.BagTopics` (``controller_state``) is taken inside the
axis's namespace, an absolute one (``/joint_states``) as it is.

Each axis of a lockstep multi-axis run has its own simulated time (its own ``<ns>/clock``),
so each is read on its own time base; axes are never mixed in one RunData.
"""

from __future__ import annotations

import dataclasses
import re
from typing import Iterable

from ptos_servo.analysis.run_data import BagTopics
from ptos_servo.errors import TopicNotFoundError


def _natural(namespace: str) -> list[object]:
    """Sort key: ``/axis2`` before ``/axis10``."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", namespace)]


def bag_axes(topics: Iterable[str], controller: str | None) -> list[str]:
    """The axes (namespaces, ``""`` for the root) of a bag whose topic names are ``topics``:
    each namespace holding the topic ``controller`` (a relative name), in natural order.
    ``[""]`` when ``controller`` is None or absolute (the topics are then as given) or no
    topic is named like it (the reader reports what is missing)."""
    if controller is None or controller.startswith("/"):
        return [""]
    suffix = "/" + controller
    found = {name[: -len(suffix)] for name in topics if name.endswith(suffix)}
    return sorted(found, key=_natural) if found else [""]


def normalise_axis(name: str) -> str:
    """An axis as given on the command line (``axis2``, ``/axis2``, ``/axis2/``) -> ``/axis2``;
    the root axis is ``""`` (``/`` or empty)."""
    stripped = name.strip("/")
    return f"/{stripped}" if stripped else ""


def select_axes(available: list[str], wanted: Iterable[str] | None, where: str) -> list[str]:
    """``available`` axes, or those of ``wanted`` (TopicNotFoundError naming the bag's axes
    for one it does not hold)."""
    if not wanted:
        return available
    chosen = [normalise_axis(w) for w in wanted]
    missing = [c or "/" for c in chosen if c not in available]
    if missing:
        listed = ", ".join(a or "/" for a in available)
        raise TopicNotFoundError(f"{where}: no axis {', '.join(missing)}; the bag's axes: {listed}")
    return chosen


def axis_topics(topics: BagTopics, axis: str) -> BagTopics:
    """``topics`` of the axis ``axis``: its relative topic names inside the namespace."""
    if not axis:
        return topics

    def inside(name: str | None) -> str | None:
        return name if name is None or name.startswith("/") else f"{axis}/{name}"

    return dataclasses.replace(topics, controller=inside(topics.controller),
                               motor=inside(topics.motor), encoder=inside(topics.encoder),
                               setpoint=inside(topics.setpoint))
