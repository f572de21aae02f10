"""Fields of a bag's topics as numpy arrays, decoded with ``mcap`` + ``mcap_ros2`` (no rclpy).

Interim bag access for the analysis: to be replaced by the project's
:mod:`ptos_servo.bag.reader` once that lands (this module is the only place the analysis
touches a bag file; :func:`read_fields` and :func:`list_topics` are its whole interface).

A bag is a rosbag2 directory (its ``*.mcap`` files read in split order) or one ``.mcap`` file.
A sample's time is the message's ``header.stamp`` when it has a non-zero one, else the
MCAP log time [ns]. A field path names a field of the decoded message, with dots for nested
fields and ``[i]`` for an element of an array: ``setpoint``, ``position[0]``, ``header.stamp.sec``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from ptos_servo.errors import BagError, TopicNotFoundError

_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")
_INDEX = re.compile(r"\[(\d+)\]")
_SPLIT_NUMBER = re.compile(r"_(\d+)\.mcap$")


@dataclass(frozen=True, eq=False)
class TopicFields:
    """One topic's samples: ``stamp`` [ns, int64] and one float array per field path."""

    topic: str
    type: str
    stamp: np.ndarray
    fields: dict[str, np.ndarray]


def mcap_files(path: str | Path) -> list[Path]:
    """The MCAP files of a bag directory (in split order) or the file itself; BagError if none."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise BagError(f"{path}: no such bag (neither a directory nor an .mcap file)")
    files = sorted(
        path.glob("*.mcap"),
        key=lambda p: (int(m.group(1)) if (m := _SPLIT_NUMBER.search(p.name)) else -1, p.name),
    )
    if not files:
        raise BagError(f"{path}: the directory holds no .mcap file")
    return files


def _reader(stream: Any) -> Any:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    return make_reader(stream, decoder_factories=[DecoderFactory()])


def list_topics(path: str | Path) -> dict[str, str]:
    """``{topic: message type}`` over every file of the bag."""
    topics: dict[str, str] = {}
    for file in mcap_files(path):
        try:
            with file.open("rb") as stream:
                summary = _reader(stream).get_summary()
        except Exception as exc:  # mcap raises many types on a damaged or foreign file
            raise BagError(f"{file}: not a readable MCAP file ({exc})") from exc
        if summary is None:
            continue
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            topics[channel.topic] = schema.name if schema is not None else ""
    return topics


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


def field_value(message: Any, field_path: str) -> Any:
    """The value at ``field_path`` in a decoded message; BagError naming the path if absent."""
    value = message
    for segment in field_path.split("."):
        match = _SEGMENT.match(segment)
        if match is None:
            raise BagError(f"field path {field_path!r}: {segment!r} is not a field name")
        try:
            value = getattr(value, match.group(1))
            for index in _INDEX.findall(match.group(2)):
                value = value[int(index)]
        except (AttributeError, IndexError, TypeError) as exc:
            raise BagError(f"field {field_path!r} is not in the message ({exc})") from exc
    return value


def _stamp_ns(message: Any, log_time: int) -> int:
    stamp = getattr(getattr(message, "header", None), "stamp", None)
    if stamp is not None:
        ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
        if ns != 0:
            return ns
    return int(log_time)


def _decoded(files: Sequence[Path], topics: Sequence[str]) -> Iterator[tuple[str, str, int, Any]]:
    for file in files:
        try:
            with file.open("rb") as stream:
                for schema, channel, message, decoded in _reader(stream).iter_decoded_messages(
                    topics=list(topics), log_time_order=True
                ):
                    yield channel.topic, schema.name, message.log_time, decoded
        except BagError:
            raise
        except Exception as exc:  # decoding errors of a foreign or damaged file
            raise BagError(f"{file}: cannot decode its messages ({exc})") from exc


def read_fields(
    path: str | Path, requests: Mapping[str, Sequence[str]]
) -> dict[str, TopicFields]:
    """Read ``{bag topic: [field path, ...]}`` in one pass; samples sorted by stamp."""
    files = mcap_files(path)
    rows: dict[str, list[tuple[int, list[float]]]] = {topic: [] for topic in requests}
    types: dict[str, str] = {}
    for topic, type_name, log_time, message in _decoded(files, list(requests)):
        types[topic] = type_name
        try:
            values = [float(field_value(message, f)) for f in requests[topic]]
        except (TypeError, ValueError) as exc:
            raise BagError(f"{topic} ({type_name}): fields {list(requests[topic])} must be "
                           f"numbers ({exc})") from exc
        rows[topic].append((_stamp_ns(message, log_time), values))
    result = {}
    for topic, samples in rows.items():
        samples.sort(key=lambda row: row[0])
        stamp = np.array([s for s, _ in samples], dtype=np.int64)
        table = np.array([v for _, v in samples], dtype=float).reshape(len(samples), -1)
        fields = {f: table[:, i] for i, f in enumerate(requests[topic])}
        result[topic] = TopicFields(topic, types.get(topic, ""), stamp, fields)
    return result
