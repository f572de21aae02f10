"""BagWriter: a bag directory as ``ros2 bag record -s mcap`` writes it in Jazzy.

``OUT/OUT_0.mcap`` (``OUT_1.mcap``... when split by size or duration) and ``OUT/metadata.yaml``
(version 9). Each MCAP file has profile ``ros2``; one schema a type (encoding ``ros2msg``, the
full concatenated definition, :mod:`.schema`); one channel a topic (encoding ``cdr``, metadata
``offered_qos_profiles`` and ``topic_type_hash``); messages with log_time = receive time and
publish_time = source time [ns]; chunks (768 KiB, zstd) with message indexes; before the
summary, the ``rosbag2`` metadata record holding the serialized bag metadata.

Durability: a chunk is written (and handed to the OS, so it survives a SIGKILL of the process)
when it reaches ``chunk_size`` bytes or when its first message was written ``max_chunk_duration``
seconds ago (default 0.1 s, measured on ``clock``, monotonic), whichever comes first. A write
checks the age; so that a quiet topic's last messages are not held back either, the owner calls
:meth:`BagWriter.flush_if_due` when nothing is written (the recorder's writer thread does, with
the returned time as its wait). A killed writer thus loses at most ``max_chunk_duration`` plus
the owner's wake-up latency of messages; ``ptos bag reindex`` repairs the file it leaves.
Deviation from rosbag2's defaults: chunk CRCs are written (rosbag2 sets noChunkCRC) so that a
corrupt chunk is detected and skipped; zstd chunk compression is on (rosbag2 preset zstd_fast).
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, Callable, Iterable

from mcap.writer import CompressionType, Writer

from ptos_servo import __version__
from ptos_servo.bag import schema
from ptos_servo.bag.errors import BagWriteError
from ptos_servo.bag.metadata import (
    ROS_DISTRO, BagMetadata, FileInfo, QosProfile, TopicInfo, qos_to_yaml, write_metadata)

CHUNK_SIZE = 768 * 1024  # mcap C++ McapWriterOptions default, which rosbag2 keeps
#: Longest time [s] a written message may wait in the chunk in progress (not yet on disk).
MAX_CHUNK_DURATION = 0.1
LIBRARY = f"ptos_servo {__version__} (mcap python)"
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}


@dataclass
class _Topic:
    name: str
    type: str
    qos: tuple[QosProfile, ...]
    type_hash: str
    definition: str
    count: int = 0


class _CountingStream:
    """The file as the mcap Writer sees it: counts the bytes written, so that ``tell()`` (called
    for every message to see whether a chunk was written) costs no ``lseek`` system call."""

    def __init__(self, stream: BinaryIO):
        self.raw = stream
        self.position = 0

    def write(self, data: bytes) -> int:
        self.position += len(data)
        return self.raw.write(data)

    def tell(self) -> int:
        return self.position

    def flush(self) -> None:
        self.raw.flush()

    def close(self) -> None:
        self.raw.close()


@dataclass
class _File:
    path: Path
    stream: _CountingStream
    writer: Writer
    channels: dict[str, int] = field(default_factory=dict)
    start: int | None = None
    end: int = 0
    count: int = 0

    def info(self) -> FileInfo:
        start = self.start or 0
        return FileInfo(self.path.name, start, self.end - start if self.count else 0, self.count)


class BagWriter:
    """Write a rosbag2-compatible MCAP bag directory; thread-safe; use as a context manager.

    ``max_bag_size`` [bytes] and ``max_bag_duration`` [s] (0 = no split) start a new file
    ``OUT_<n>.mcap`` once the current one reaches them, as rosbag2's splitting does.
    ``max_chunk_duration`` [s] (0 = chunks closed by size only) bounds how long a written message
    stays in the chunk in progress, on ``clock`` [s] (see the module docstring).
    """

    def __init__(self, out_dir: str | os.PathLike[str], *, compression: str = "zstd",
                 chunk_size: int = CHUNK_SIZE, max_bag_size: int = 0,
                 max_bag_duration: float = 0.0, custom_data: dict[str, str] | None = None,
                 max_chunk_duration: float = MAX_CHUNK_DURATION,
                 clock: Callable[[], float] = time.monotonic):
        self.path = Path(out_dir)
        if compression not in COMPRESSIONS:
            raise BagWriteError(f"compression={compression!r} not one of {sorted(COMPRESSIONS)}")
        if chunk_size <= 0 or max_bag_size < 0 or not max_bag_duration >= 0 or not (
                0 <= max_chunk_duration < float("inf")):
            raise BagWriteError(
                f"chunk_size={chunk_size} must be > 0, max_bag_size={max_bag_size}, "
                f"max_bag_duration={max_bag_duration} and max_chunk_duration="
                f"{max_chunk_duration} s must be >= 0 (and finite)")
        if self.path.exists():
            raise BagWriteError(f"output {self.path} already exists")
        try:
            self.path.mkdir(parents=True)
        except OSError as exc:
            raise BagWriteError(f"cannot create {self.path}: {exc}") from None
        self._compression = COMPRESSIONS[compression]
        self._chunk_size = chunk_size
        self._max_size = max_bag_size
        self._max_duration_ns = int(max_bag_duration * 1e9)
        self._max_chunk_duration = float(max_chunk_duration)
        self._clock = clock
        #: clock() when the first message of the chunk in progress was written (None: empty)
        self._chunk_since: float | None = None
        self._custom_data = dict(custom_data or {})
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._closed_files: list[FileInfo] = []
        self._lock = threading.RLock()
        self._closed = False
        self._file: _File | None = None
        self._file = self._open_file(0)

    # -- topics and messages -------------------------------------------------------------
    def add_topic(self, name: str, type_name: str,
                  offered_qos_profiles: Iterable[QosProfile] = (),
                  type_description_hash: str | None = None,
                  definition: str | None = None) -> None:
        """Register a topic; the definition and hash default to the installed ones.

        Raises UnknownTypeError when ``definition`` is None and the type is not installed.
        Registering a topic again with the same type does nothing.
        """
        with self._lock:
            self._check_open()
            if name in self._topics:
                if self._topics[name].type != type_name:
                    raise BagWriteError(f"topic {name} already registered with type "
                                        f"{self._topics[name].type}, not {type_name}")
                return
            topic = _Topic(
                name, type_name, tuple(offered_qos_profiles),
                schema.type_hash(type_name) if type_description_hash is None
                else type_description_hash,
                schema.full_definition(type_name) if definition is None else definition)
            self._topics[name] = topic
            self._register(self._current(), topic)

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None,
              ) -> None:
        """Append one serialized (CDR) message; times in ns, publish_time defaults to log_time."""
        with self._lock:
            self._check_open()
            info = self._topics.get(topic)
            if info is None:
                raise BagWriteError(f"topic {topic} was not added to the bag")
            if self._should_split(log_time):
                self._split()
            current = self._current()
            before = current.stream.position
            current.writer.add_message(
                current.channels[topic], log_time, data,
                log_time if publish_time is None else publish_time)
            if current.stream.position != before:  # the chunk was full and is written
                current.stream.flush()  # to the OS: it survives a SIGKILL
                self._chunk_since = None
            elif self._max_chunk_duration:
                now = self._clock()
                if self._chunk_since is None:
                    self._chunk_since = now
                elif now - self._chunk_since >= self._max_chunk_duration:
                    self.flush()
            current.start = log_time if current.start is None else min(current.start, log_time)
            current.end = max(current.end, log_time)
            current.count += 1
            info.count += 1

    def flush(self) -> None:
        """Close the chunk in progress so that everything written so far is on disk."""
        with self._lock:
            if self._file is not None:
                self._file.writer.flush()
            self._chunk_since = None

    def flush_if_due(self) -> float | None:
        """Close the chunk in progress if its first message is ``max_chunk_duration`` old.

        Returns the time [s] until the chunk then in progress is due (None: no message is
        waiting, or chunks are closed by size only); call again at the latest after it.
        """
        with self._lock:
            if self._closed:
                return None
            return self._flush_if_due()

    def _flush_if_due(self) -> float | None:
        if self._chunk_since is None or not self._max_chunk_duration:
            return None
        remaining = self._chunk_since + self._max_chunk_duration - self._clock()
        if remaining > 0:
            return remaining
        self.flush()
        return None

    def close(self) -> BagMetadata:
        """Finish the current file (summary, index, ``rosbag2`` record), write metadata.yaml."""
        with self._lock:
            if self._closed:
                return self.metadata()
            self._finish_file(self._current())
            self._closed = True
            metadata = self.metadata()
            write_metadata(self.path, metadata)
            return metadata

    def metadata(self) -> BagMetadata:
        """The bag's metadata so far (what metadata.yaml will hold)."""
        with self._lock:
            files = self._closed_files + ([self._file.info()] if self._file else [])
            used = [f for f in files if f.message_count]
            start = min((f.starting_time for f in used), default=0)
            end = max((f.starting_time + f.duration for f in used), default=0)
            topics = tuple(
                TopicInfo(t.name, t.type, "cdr", t.qos, t.type_hash, t.count)
                for t in self._topics.values())
            return BagMetadata(
                topics=topics, files=tuple(files), starting_time=start, duration=end - start,
                message_count=sum(f.message_count for f in files),
                custom_data=dict(self._custom_data))

    @property
    def topics(self) -> dict[str, str]:
        """``{topic: type}`` of the registered topics."""
        with self._lock:
            return {name: t.type for name, t in self._topics.items()}

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- files ---------------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise BagWriteError(f"bag {self.path} is closed")

    def _open_file(self, index: int) -> _File:
        path = self.path / f"{self.path.name}_{index}.mcap"
        stream = _CountingStream(open(path, "wb"))  # noqa: SIM115 - closed in _finish_file
        writer = Writer(stream, chunk_size=self._chunk_size,  # type: ignore[arg-type]
                        compression=self._compression)  # (write, tell, flush: all it uses)
        writer.start(profile="ros2", library=LIBRARY)
        stream.flush()
        opened = _File(path, stream, writer)
        self._schemas = {}
        for topic in self._topics.values():
            self._register(opened, topic)
        return opened

    def _register(self, target: _File, topic: _Topic) -> None:
        schema_id = self._schemas.get(topic.type)
        if schema_id is None:
            encoding = "ros2msg" if topic.definition else "unknown"
            schema_id = target.writer.register_schema(
                topic.type, encoding, topic.definition.encode("utf-8"))
            self._schemas[topic.type] = schema_id
        target.channels[topic.name] = target.writer.register_channel(
            topic.name, "cdr", schema_id,
            {"offered_qos_profiles": qos_to_yaml(topic.qos), "topic_type_hash": topic.type_hash})

    def _current(self) -> _File:
        assert self._file is not None, "a file is open while the bag is"
        return self._file

    def _should_split(self, log_time: int) -> bool:
        current = self._current()
        if not current.count:
            return False
        if self._max_size and current.stream.tell() >= self._max_size:
            return True
        return bool(self._max_duration_ns and current.start is not None
                    and log_time - current.start >= self._max_duration_ns)

    def _split(self) -> None:
        self._finish_file(self._current())
        self._file = self._open_file(len(self._closed_files))

    def _finish_file(self, current: _File) -> None:
        self._closed_files.append(current.info())
        self._file = None
        self._chunk_since = None
        current.writer.add_metadata(
            "rosbag2",
            {"serialized_metadata": self.metadata().to_yaml(), "ROS_DISTRO": ROS_DISTRO})
        current.writer.finish()
        current.stream.close()
