"""Repair a bag left by a recorder that was killed (SIGKILL) or a truncated copy.

Each ``.mcap`` file of the bag without a valid summary is rewritten from what
:func:`ptos_servo.bag.reader.scan_records` can read (every complete, CRC-valid chunk): same
header profile, schemas, channels and messages, with chunk index, statistics, summary and a
fresh ``rosbag2`` metadata record; the damaged original is kept as ``<name>.mcap.damaged``.
Then metadata.yaml (version 9) is written from the files, as ``ros2 bag reindex`` does.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mcap.writer import Writer

from ptos_servo.bag.access import exists
from ptos_servo.bag.errors import BagNotFoundError, BagWriteError
from ptos_servo.bag.metadata import ROS_DISTRO, BagMetadata, write_metadata
from ptos_servo.bag.reader import (
    FileScan, bag_files, metadata_from_scans, scan_file, scan_records)
from ptos_servo.bag.writer import CHUNK_SIZE, LIBRARY


@dataclass(frozen=True)
class ReindexResult:
    """What :func:`reindex` did: files rewritten, problems found, the new metadata."""

    rewritten: tuple[Path, ...]
    problems: tuple[str, ...]
    metadata: BagMetadata


def rewrite_file(scan: FileScan, target: Path) -> None:
    """Write the readable content of ``scan`` to ``target`` as a complete, indexed MCAP."""
    assert scan.messages is not None, "rewrite needs a scanned (not indexed) file"
    with open(target, "wb") as stream:
        writer = Writer(stream, chunk_size=CHUNK_SIZE)
        writer.start(profile="ros2", library=LIBRARY)
        schema_ids = {old: writer.register_schema(s.name, s.encoding, s.data)
                      for old, s in sorted(scan.schemas.items())}
        channel_ids = {old: writer.register_channel(
                           c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0),
                           dict(c.metadata))
                       for old, c in sorted(scan.channels.items())}
        for message in scan.messages:
            writer.add_message(channel_ids[message.channel_id], message.log_time,
                               message.data, message.publish_time, message.sequence)
        for record in scan.metadata:
            if record.name != "rosbag2":
                writer.add_metadata(record.name, dict(record.metadata))
        metadata = metadata_from_scans([scan], scan.path.parent)
        writer.add_metadata("rosbag2", {"serialized_metadata": metadata.to_yaml(),
                                        "ROS_DISTRO": ROS_DISTRO})
        writer.finish()


def _repair(scan: FileScan, file: Path) -> None:
    """Rewrite ``file`` from ``scan``, keeping the original as ``<name>.mcap.damaged``."""
    tmp = file.with_suffix(".mcap.tmp")
    try:
        rewrite_file(scan, tmp)
        file.replace(file.with_suffix(".mcap.damaged"))
        tmp.replace(file)
    except OSError as exc:
        raise BagWriteError(f"cannot repair {file}: {exc.strerror or exc}") from None


def reindex(bag: str | Path) -> ReindexResult:
    """Repair every damaged file of the bag directory (or single file) and write metadata.yaml."""
    path = Path(bag)
    if not exists(path):
        raise BagNotFoundError(f"bag {path} does not exist")
    base = path if path.is_dir() else path.parent
    files = bag_files(base) if path.is_dir() else [path]
    if not files:
        raise BagNotFoundError(f"bag {base}: no .mcap file to index")
    rewritten: list[Path] = []
    problems: list[str] = []
    scans = []
    for file in files:
        indexed = scan_file(file).indexed
        scan = scan_records(file)  # full read: also finds corrupt chunks of an indexed file
        if not indexed or scan.problems:
            problems += scan.problems or [f"{file}: no summary or index"]
            _repair(scan, file)
            rewritten.append(file)
            scan = scan_file(file)
        scans.append(scan)
    metadata = metadata_from_scans(scans, base)
    if path.is_dir():
        try:
            write_metadata(base, metadata)
        except OSError as exc:
            raise BagWriteError(f"cannot write {base}/metadata.yaml: {exc.strerror or exc}") \
                from None
    return ReindexResult(tuple(rewritten), tuple(problems), metadata)
