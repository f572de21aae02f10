"""BagReader: raw messages of a rosbag2 MCAP bag, in log-time order, without rclpy.

Accepts a bag directory (with metadata.yaml of version 4 to 9, or without one), a split bag,
or a single ``.mcap`` file. A file with a valid summary is read through its chunk index; a
file without one (a recorder killed by SIGKILL, a truncated copy) or with a corrupt chunk is
scanned record by record: complete chunks are kept, a chunk failing its CRC or decompression
is skipped, and each loss is reported as a warning (``BagReader.warnings`` and the
:mod:`warnings` module). Times are ns since the epoch (or since the recording's clock origin).
"""

from __future__ import annotations

import heapq
import re
import struct
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator

import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from ptos_servo.bag.access import exists, list_directory, open_for_reading
from ptos_servo.bag.errors import BagFormatError, BagNotFoundError, BagWarning
from ptos_servo.bag.metadata import (
    METADATA_FILENAME, BagMetadata, FileInfo, TopicInfo, qos_from_yaml, read_metadata)

#: What a damaged file can raise while being parsed.
PARSE_ERRORS = (McapError, EOFError, ValueError, KeyError, IndexError, OSError, MemoryError,
                UnicodeDecodeError, struct.error)


@dataclass(frozen=True)
class RawMessage:
    """One serialized message as stored: times [ns], CDR bytes."""

    topic: str
    type: str
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class FileScan:
    """What is readable in one MCAP file."""

    path: Path
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    counts: dict[int, int] = field(default_factory=dict)
    indexed: bool = False
    #: messages of a file read by scanning (no index), in log-time order
    messages: list[Message] | None = None
    start: int = 0
    end: int = 0
    problems: list[str] = field(default_factory=list)


def scan_records(path: Path) -> FileScan:
    """Read ``path`` record by record, keeping everything up to the first unreadable byte.

    Chunks failing their CRC or decompression are skipped; a truncated tail ends the scan.
    """
    scan = FileScan(path, messages=[])
    assert scan.messages is not None
    with open_for_reading(path) as stream:
        reader = StreamReader(stream, emit_chunks=True, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    try:
                        records = breakup_chunk(record, validate_crc=True)
                    except PARSE_ERRORS as exc:
                        scan.problems.append(
                            f"{path}: skipped a corrupt chunk ({record.message_start_time}.."
                            f"{record.message_end_time} ns): {type(exc).__name__}: {exc}")
                        continue
                else:
                    records = [record]
                for inner in records:
                    if isinstance(inner, Schema):
                        scan.schemas[inner.id] = inner
                    elif isinstance(inner, Channel):
                        scan.channels[inner.id] = inner
                    elif isinstance(inner, Message):
                        scan.messages.append(inner)
                    elif isinstance(inner, Metadata):
                        scan.metadata.append(inner)
        except PARSE_ERRORS as exc:
            scan.problems.append(
                f"{path}: unreadable after {stream.tell()} of {path.stat().st_size} bytes "
                f"({type(exc).__name__}: {exc}); kept {len(scan.messages)} messages before it "
                "(run `ptos bag reindex` to repair the file)")
    scan.messages = [m for m in scan.messages if m.channel_id in scan.channels]
    scan.messages.sort(key=lambda m: m.log_time)
    for message in scan.messages:
        scan.counts[message.channel_id] = scan.counts.get(message.channel_id, 0) + 1
    if scan.messages:
        scan.start, scan.end = scan.messages[0].log_time, scan.messages[-1].log_time
    return scan


def scan_file(path: Path) -> FileScan:
    """Summary of ``path`` from its index, or :func:`scan_records` when it has none.

    BagError (one line: missing, a directory, no permission) when the file cannot be opened,
    BagFormatError when nothing of it is readable MCAP.
    """
    opened = open_for_reading(path)
    try:
        with opened as stream:
            reader = SeekingReader(stream, validate_crcs=True)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise BagFormatError("no summary")
            scan = FileScan(path, dict(summary.schemas), dict(summary.channels), indexed=True)
            scan.metadata = list(reader.iter_metadata())
            scan.counts = dict(summary.statistics.channel_message_counts)
            scan.start = summary.statistics.message_start_time
            scan.end = summary.statistics.message_end_time
            return scan
    except (BagFormatError, *PARSE_ERRORS):
        scan = scan_records(path)
        if not scan.channels and scan.problems:
            raise BagFormatError(
                f"{path}: not a readable MCAP file ({scan.problems[0]})") from None
        return scan


def bag_files(directory: Path) -> list[Path]:
    """The ``.mcap`` entries of a directory in split order (``X_2`` before ``X_10``).

    BagError when the directory cannot be listed (permission).
    """
    def key(path: Path) -> tuple[Any, ...]:
        return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", path.name))

    return sorted((p for p in list_directory(directory) if p.suffix == ".mcap"), key=key)


def topics_from_scans(scans: Iterable[FileScan]) -> tuple[TopicInfo, ...]:
    """Topics as rosbag2 reports them from MCAP channels (schema name = type)."""
    found: dict[str, TopicInfo] = {}
    counts: dict[str, int] = {}
    for scan in scans:
        for channel_id, channel in scan.channels.items():
            counts[channel.topic] = counts.get(channel.topic, 0) + scan.counts.get(channel_id, 0)
            if channel.topic in found:
                continue
            schema = scan.schemas.get(channel.schema_id)
            found[channel.topic] = TopicInfo(
                name=channel.topic, type=schema.name if schema else "",
                serialization_format=channel.message_encoding,
                offered_qos_profiles=qos_from_yaml(
                    channel.metadata.get("offered_qos_profiles", "")),
                type_description_hash=channel.metadata.get("topic_type_hash", ""))
    return tuple(TopicInfo(**{**t.__dict__, "message_count": counts[t.name]})
                 for t in found.values())


def metadata_from_scans(scans: list[FileScan], base: Path) -> BagMetadata:
    """The metadata.yaml rosbag2 would write for these files (as ``ros2 bag reindex``)."""
    files = tuple(
        FileInfo(str(s.path.relative_to(base)) if s.path.is_relative_to(base) else s.path.name,
                 s.start, s.end - s.start, sum(s.counts.values())) for s in scans)
    used = [f for f in files if f.message_count]
    start = min((f.starting_time for f in used), default=0)
    end = max((f.starting_time + f.duration for f in used), default=0)
    distro = ""
    for scan in scans:
        for record in scan.metadata:
            if record.name == "rosbag2":
                distro = record.metadata.get("ROS_DISTRO", "") or _distro(record) or distro
    return BagMetadata(topics=topics_from_scans(scans), files=files, starting_time=start,
                       duration=end - start, message_count=sum(f.message_count for f in files),
                       ros_distro=distro)


def _distro(record: Metadata) -> str:
    try:
        return str(yaml.safe_load(record.metadata.get("serialized_metadata", "")).get(
            "ros_distro", ""))
    except (yaml.YAMLError, AttributeError):
        return ""


class BagReader:
    """Read a bag: ``BagReader(path).messages(topics=[...])`` yields :class:`RawMessage`."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not exists(self.path):
            raise BagNotFoundError(f"bag {self.path} does not exist")
        if self.path.is_dir():
            base = self.path
            if exists(base / METADATA_FILENAME):
                listed = read_metadata(base)
                files = [base / p for p in listed.relative_file_paths]
                missing = [str(f) for f in files if not exists(f)]
                if missing:
                    raise BagNotFoundError(
                        f"bag {base}: {', '.join(missing)} listed in {METADATA_FILENAME} "
                        f"missing (run `ptos bag reindex {base}` to index the files present)")
            else:
                listed = None
                files = bag_files(base)
                if not files:
                    raise BagNotFoundError(f"bag {base}: no metadata.yaml and no .mcap file")
        else:
            base, listed, files = self.path.parent, None, [self.path]
        self.scans = [scan_file(f) for f in files]
        self.warnings: list[str] = [p for s in self.scans for p in s.problems]
        for problem in self.warnings:
            warnings.warn(problem, BagWarning, stacklevel=2)
        self.metadata: BagMetadata = listed or metadata_from_scans(self.scans, base)
        found = {t.name: t for t in topics_from_scans(self.scans)}
        self.topics: dict[str, TopicInfo] = {t.name: t for t in self.metadata.topics}
        for name, topic in found.items():  # topics missing from an older metadata.yaml
            self.topics.setdefault(name, topic)

    @property
    def start_time(self) -> int:
        """log_time of the first message [ns], from the files (metadata.yaml may disagree)."""
        starts = [s.start for s in self.scans if any(s.counts.values())]
        return min(starts) if starts else self.metadata.starting_time

    @property
    def end_time(self) -> int:
        """log_time of the last message [ns], from the files."""
        ends = [s.end for s in self.scans if any(s.counts.values())]
        return max(ends) if ends else self.metadata.starting_time + self.metadata.duration

    def schema(self, type_name: str) -> Schema | None:
        """The MCAP schema of ``type_name`` stored in the bag (None if absent)."""
        for scan in self.scans:
            for schema in scan.schemas.values():
                if schema.name == type_name and schema.data:
                    return schema
        return None

    def messages(self, topics: Iterable[str] | None = None, start: int | None = None,
                 end: int | None = None) -> Iterator[RawMessage]:
        """Raw messages of ``topics`` (all if None) with ``start <= log_time < end``, in order."""
        wanted = None if topics is None else set(topics)
        streams = [self._file_messages(scan, wanted, start, end) for scan in self.scans]
        yield from heapq.merge(*streams, key=lambda m: m.log_time)

    def _file_messages(self, scan: FileScan, wanted: set[str] | None, start: int | None,
                       end: int | None) -> Iterator[RawMessage]:
        last, at_last = -1, 0
        if scan.indexed:
            opened = open_for_reading(scan.path)
            try:
                with opened as stream:
                    reader = SeekingReader(stream, validate_crcs=True)
                    for schema, channel, message in reader.iter_messages(
                            topics=None if wanted is None else sorted(wanted),
                            starting_at=start, ending_before=end):
                        at_last = at_last + 1 if message.log_time == last else 1
                        last = message.log_time
                        yield self._raw(schema, channel, message)
                return
            except PARSE_ERRORS as exc:
                problem = f"{scan.path}: indexed read failed ({type(exc).__name__}: {exc})"
                rescan = scan_records(scan.path)
                for text in [problem, *rescan.problems]:
                    self.warnings.append(text)
                    warnings.warn(text, BagWarning, stacklevel=3)
                scan.schemas, scan.channels = rescan.schemas, rescan.channels
                scan.messages, scan.indexed = rescan.messages, False
        for message in scan.messages or []:
            channel = scan.channels[message.channel_id]
            if wanted is not None and channel.topic not in wanted:
                continue
            if (start is not None and message.log_time < start) or (
                    end is not None and message.log_time >= end):
                continue
            if message.log_time < last:
                continue  # already yielded before the indexed read failed
            if message.log_time == last and at_last > 0:
                at_last -= 1
                continue
            yield self._raw(scan.schemas.get(channel.schema_id), channel, message)

    def _raw(self, schema: Schema | None, channel: Channel, message: Message) -> RawMessage:
        type_name = schema.name if schema else self.topics.get(
            channel.topic, TopicInfo(channel.topic, "")).type
        return RawMessage(channel.topic, type_name, message.log_time, message.publish_time,
                          message.data)
