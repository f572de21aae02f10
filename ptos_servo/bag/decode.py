"""Decoding of raw bag messages and numpy arrays of message fields for analysis.

A message is decoded with its installed Python class (``pkg.msg.Type`` imported with
importlib) and ``rclpy.serialization.deserialize_message`` (both imported lazily, so reading raw
messages needs neither), or, when the type is not installed or rclpy is unavailable, with
``mcap_ros2``'s dynamic decoder built from the bag's own ``ros2msg`` schema.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
from mcap.records import Schema

from ptos_servo.bag.errors import BagError, UnknownTypeError
from ptos_servo.bag.reader import BagReader, RawMessage
from ptos_servo.bag.schema import parse_type_name, split_action_part


def message_class(type_name: str) -> type | None:
    """The installed Python class of ``pkg/msg/Type``, or None when it is not importable.

    An action's message ``pkg/action/Name_Part`` is rosidl's ``Name.Goal``, ``Name.Result``,
    ``Name.Feedback`` or ``Name.Impl.FeedbackMessage`` of ``pkg.action``.
    """
    package, namespace, name = parse_type_name(type_name)
    try:
        module = importlib.import_module(f"{package}.{namespace}")
        if namespace == "msg":
            return getattr(module, name)
        action, part = split_action_part(name)
        interface = getattr(module, action)
        return getattr(interface.Impl if part == "FeedbackMessage" else interface, part)
    except (ImportError, AttributeError, UnknownTypeError):
        return None


def _rclpy_decoder(type_name: str) -> Callable[[bytes], Any] | None:
    cls = message_class(type_name)
    if cls is None:
        return None
    try:
        from rclpy.serialization import deserialize_message
    except ImportError:
        return None
    return lambda data: deserialize_message(data, cls)


def _schema_decoder(schema: Schema | None) -> Callable[[bytes], Any] | None:
    if schema is None or schema.encoding != "ros2msg" or not schema.data:
        return None
    from mcap_ros2.decoder import DecoderFactory

    return DecoderFactory().decoder_for("cdr", schema)


class MessageDecoder:
    """Decode :class:`RawMessage` of one bag; ``prefer_schema`` skips the installed classes."""

    def __init__(self, reader: BagReader, prefer_schema: bool = False):
        self._reader = reader
        self._prefer_schema = prefer_schema
        self._decoders: dict[str, Callable[[bytes], Any]] = {}

    def decoder(self, type_name: str) -> Callable[[bytes], Any]:
        """The decoding function of ``type_name``; UnknownTypeError if neither source has it."""
        found = self._decoders.get(type_name)
        if found is None:
            sources = [lambda: _schema_decoder(self._reader.schema(type_name)),
                       lambda: _rclpy_decoder(type_name)]
            last: Exception | None = None
            for source in sources if self._prefer_schema else reversed(sources):
                try:
                    found = source()
                except Exception as exc:  # noqa: BLE001 - a malformed schema: try the next
                    last = exc
                    found = None
                else:
                    last = None
                if found is not None:
                    break
            if found is None:
                detail = f" ({last})" if last else ""
                raise UnknownTypeError(
                    f"cannot decode {type_name or '(untyped)'}: not installed and no ros2msg "
                    f"schema in bag {self._reader.path}{detail}")
            self._decoders[type_name] = found
        return found

    def __call__(self, message: RawMessage) -> Any:
        try:
            return self.decoder(message.type)(message.data)
        except BagError:
            raise
        except Exception as exc:  # noqa: BLE001 - corrupt CDR from a bag: report, not crash
            raise BagError(f"cannot decode a {message.type} message on {message.topic} at "
                           f"log_time {message.log_time}: {type(exc).__name__}: {exc}") from None


def field_value(message: Any, path: str) -> Any:
    """``message.a.b[1]`` for ``path = "a.b[1]"``; a Time/Duration becomes int ns."""
    value = message
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", path):
        try:
            value = value[int(part[1:-1])] if part.startswith("[") else getattr(value, part)
        except (AttributeError, IndexError, TypeError):
            raise BagError(f"message {type(message).__name__} has no field {path!r}") from None
    if hasattr(value, "sec") and (hasattr(value, "nanosec") or hasattr(value, "nsec")):
        return value.sec * 1_000_000_000 + getattr(value, "nanosec", getattr(value, "nsec", 0))
    return value


def read_topic_arrays(bag: str | Path | BagReader, topic: str,
                      fields: Iterable[str]) -> dict[str, np.ndarray]:
    """Numpy arrays of ``fields`` (paths such as ``"position"``, ``"header.stamp"``, ``"a[0]"``).

    Also returned: ``log_time`` and ``publish_time`` [ns, int64] of each message. A
    ``builtin_interfaces/Time`` field comes as int64 ns (float seconds since the epoch would
    lose ~0.2 us). BagError if the topic is absent.
    """
    reader = bag if isinstance(bag, BagReader) else BagReader(bag)
    if topic not in reader.topics:
        raise BagError(f"bag {reader.path} has no topic {topic} "
                       f"(topics: {', '.join(sorted(reader.topics)) or 'none'})")
    names = list(fields)
    decode = MessageDecoder(reader)
    columns: dict[str, list[Any]] = {name: [] for name in ["log_time", "publish_time", *names]}
    for raw in reader.messages(topics=[topic]):
        message = decode(raw)
        columns["log_time"].append(raw.log_time)
        columns["publish_time"].append(raw.publish_time)
        for name in names:
            columns[name].append(field_value(message, name))
    return {name: np.asarray(values) for name, values in columns.items()}
