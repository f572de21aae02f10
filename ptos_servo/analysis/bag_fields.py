"""Fields of a bag's topics as numpy arrays, for the analysis (no rclpy).

The analysis's only door to bag files; it reads with the project's
:class:`ptos_servo.bag.reader.BagReader` (bag directory, split bag or single ``.mcap``,
damaged files) and decodes with the bag's own ``ros2msg`` schemas, so no message package
and no rclpy need be installed.

A sample's time is the message's ``header.stamp`` [ns] when every topic read carries
stamps, else the MCAP log time [ns] for all of them, so that the topics of one read share
one time base (a set-point on std_msgs/Float64 has no header). The choice is made for the
whole read, never per message: a lockstep run's first sample is stamped exactly 0 on
simulated time, and must stay first.
A field path names a field of the decoded message, with dots for nested fields and ``[i]``
for an element of an array: ``setpoint``, ``position[0]``, ``header.stamp``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ptos_servo.bag.decode import MessageDecoder, field_value
from ptos_servo.bag.reader import BagReader
from ptos_servo.errors import BagError, TopicNotFoundError


@dataclass(frozen=True, eq=False)
class TopicFields:
    """One topic's samples: ``stamp`` [ns, int64] and one float array per field path."""

    topic: str
    type: str
    stamp: np.ndarray
    fields: dict[str, np.ndarray]


def open_bag(path: str | Path) -> BagReader:
    """The bag at ``path``; BagError (one line) if it is not a readable bag."""
    return BagReader(path)


def list_topics(bag: BagReader) -> dict[str, str]:
    """``{topic: message type}`` of the bag."""
    return {name: info.type for name, info in bag.topics.items()}


def resolve_topic(wanted: str, available: Mapping[str, str]) -> str | None:
    """The bag topic ``wanted`` refers to: exact, with a leading ``/``, or a unique namespaced one."""
    for name in (wanted, "/" + wanted.lstrip("/")):
        if name in available:
            return name
    suffix = "/" + wanted.lstrip("/")
    matches = [name for name in available if name.endswith(suffix)]
    return matches[0] if len(matches) == 1 else None


def require_topic(path: str | Path, wanted: str, available: Mapping[str, str]) -> str:
    """:func:`resolve_topic` or TopicNotFoundError listing the bag's topics."""
    found = resolve_topic(wanted, available)
    if found is None:
        listed = ", ".join(f"{name} ({kind})" for name, kind in sorted(available.items())) or "none"
        raise TopicNotFoundError(f"{path}: no topic {wanted!r}; the bag's topics: {listed}")
    return found


def _header_stamp(message: Any) -> int | None:
    header = getattr(message, "header", None)
    if header is None or not hasattr(header, "stamp"):
        return None
    return int(field_value(header, "stamp"))


def read_fields(bag: BagReader, requests: Mapping[str, Sequence[str]]) -> dict[str, TopicFields]:
    """Read ``{bag topic: [field path, ...]}`` in one pass; samples sorted by time (stable)."""
    decode = MessageDecoder(bag, prefer_schema=True)
    rows: dict[str, list[tuple[int, int | None, list[float]]]] = {topic: [] for topic in requests}
    for raw in bag.messages(topics=list(requests)):
        message = decode(raw)
        try:
            values = [float(field_value(message, f)) for f in requests[raw.topic]]
        except (TypeError, ValueError) as exc:
            raise BagError(f"{raw.topic} ({raw.type}): fields {list(requests[raw.topic])} must be "
                           f"numbers ({exc})") from exc
        rows[raw.topic].append((raw.log_time, _header_stamp(message), values))
    stamped = all(any(stamp for _, stamp, _ in samples) for samples in rows.values() if samples)
    result = {}
    for topic, samples in rows.items():
        times = np.array([stamp if stamped else log for log, stamp, _ in samples], dtype=np.int64)
        order = np.argsort(times, kind="stable")
        table = np.array([v for _, _, v in samples], dtype=float).reshape(len(samples), -1)[order]
        result[topic] = TopicFields(topic, bag.topics[topic].type if topic in bag.topics else "",
                                    times[order], {f: table[:, i] for i, f in enumerate(requests[topic])})
    return result
