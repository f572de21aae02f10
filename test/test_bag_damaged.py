"""Bad input: truncated file, corrupt chunk, missing file, unknown type, killed writer."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import cli_helpers
import pytest
from mcap.reader import make_reader

from bag_fixtures import Written, write_reference_bag
from ptos_servo.bag.decode import MessageDecoder
from ptos_servo.bag.errors import BagFormatError, BagNotFoundError, UnknownTypeError
from ptos_servo.bag.metadata import read_metadata
from ptos_servo.bag.reader import BagReader, BagWarning
from ptos_servo.bag.writer import BagWriter
from ros_helpers import isolated_ros_environment


def ptos(*args: str) -> subprocess.CompletedProcess[str]:
    return cli_helpers.ptos(*args)


def assert_one_line_error(result: subprocess.CompletedProcess[str], *words: str) -> None:
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ptos: error:"), result.stderr
    for word in words:
        assert word in lines[0]


@pytest.fixture
def small_chunks(tmp_path: Path) -> Written:
    return write_reference_bag(tmp_path / "bag", n=300, chunk_size=8_000)


def test_truncated_file_gives_the_complete_chunks_and_a_warning(small_chunks: Written) -> None:
    path = small_chunks.path / "bag_0.mcap"
    data = path.read_bytes()
    cut = len(data) * 6 // 10
    with open(path, "rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    complete = [c for c in chunks if c.chunk_start_offset + c.chunk_length <= cut]
    assert 0 < len(complete) < len(chunks)
    path.write_bytes(data[:cut])
    with pytest.warns(BagWarning, match="unreadable after"):
        reader = BagReader(small_chunks.path)
    got = [(m.topic, m.log_time) for m in reader.messages()]
    assert got == [r[:2] for r in small_chunks.records
                   if r[1] <= complete[-1].message_end_time]  # every complete chunk, no more
    info = ptos("bag", "info", small_chunks.path)
    assert info.returncode == 0 and "warning:" in info.stdout and "Traceback" not in info.stderr


def test_file_cut_inside_its_header_or_not_mcap(tmp_path: Path, small_chunks: Written) -> None:
    path = small_chunks.path / "bag_0.mcap"
    path.write_bytes(path.read_bytes()[:12])
    with pytest.raises(BagFormatError, match="not a readable MCAP"):
        BagReader(path)
    other = tmp_path / "x.mcap"
    other.write_text("hello, not a bag")
    with pytest.raises(BagFormatError):
        BagReader(other)
    assert_one_line_error(ptos("bag", "info", other), "not a readable MCAP")


def test_corrupt_chunk_is_skipped_with_a_warning(small_chunks: Written) -> None:
    path = small_chunks.path / "bag_0.mcap"
    with open(path, "rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert len(chunks) >= 5
    bad = chunks[2]
    data = bytearray(path.read_bytes())
    middle = bad.chunk_start_offset + bad.chunk_length // 2
    data[middle: middle + 16] = bytes(16)
    path.write_bytes(bytes(data))
    reader = BagReader(small_chunks.path)
    with pytest.warns(BagWarning, match="corrupt chunk"):
        got = [(m.topic, m.log_time) for m in reader.messages()]
    expected = [r[:2] for r in small_chunks.records
                if not bad.message_start_time <= r[1] <= bad.message_end_time]
    assert got == expected and len(expected) < len(small_chunks.records)


def test_missing_file_of_split_bag(tmp_path: Path) -> None:
    written = write_reference_bag(tmp_path / "split", n=1000, max_bag_size=30_000,
                                  chunk_size=10_000)
    (written.path / "split_1.mcap").unlink()
    with pytest.raises(BagNotFoundError, match="split_1.mcap"):
        BagReader(written.path)
    assert_one_line_error(ptos("bag", "info", written.path), "split_1.mcap", "missing")
    assert_one_line_error(ptos("bag", "info", tmp_path / "nothing"), "does not exist")


def test_unknown_type_decoded_from_the_bags_schema_or_a_clear_error(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "b") as writer:
        writer.add_topic("/thing", "fake_msgs/msg/Thing", definition="int32 a\nstring b\n")
        writer.add_topic("/blob", "fake_msgs/msg/Blob", definition="")
        writer.write("/thing", b"\x00\x01\x00\x00" + (7).to_bytes(4, "little")
                     + (3).to_bytes(4, "little") + b"hi\x00", 10)
        writer.write("/blob", b"\x00\x01\x00\x00", 20)
    reader = BagReader(tmp_path / "b")
    thing, blob = list(reader.messages())
    decode = MessageDecoder(reader)
    assert (decode(thing).a, decode(thing).b) == (7, "hi")
    with pytest.raises(UnknownTypeError, match="fake_msgs/msg/Blob"):
        decode(blob)


WRITER_KILLED = textwrap.dedent("""
    import os, signal, sys
    from ptos_servo.bag.writer import BagWriter
    writer = BagWriter(sys.argv[1], chunk_size=4096, max_chunk_duration=0)  # size only
    writer.add_topic("/s", "std_msgs/msg/String")
    for i in range(5000):
        text = f"message {i}".encode() + b"\\x00"
        writer.write("/s", b"\\x00\\x01\\x00\\x00" + len(text).to_bytes(4, "little") + text,
                     1_000_000 * (i + 1))
    os.kill(os.getpid(), signal.SIGKILL)
""")


@pytest.mark.ros
def test_writer_killed_by_sigkill_is_readable_and_reindexable(tmp_path: Path) -> None:
    from rosbags.rosbag2 import Reader

    out = tmp_path / "killed"
    result = subprocess.run([sys.executable, "-c", WRITER_KILLED, str(out)],
                            env=isolated_ros_environment(), capture_output=True, timeout=60)
    assert result.returncode == -9, result.stderr
    assert not (out / "metadata.yaml").exists()
    with pytest.warns(BagWarning):
        reader = BagReader(out)
    got = [m.log_time for m in reader.messages()]
    assert 4000 < len(got) < 5000 and got == [1_000_000 * (i + 1) for i in range(len(got))]
    fixed = ptos("bag", "reindex", out)
    assert fixed.returncode == 0, fixed.stderr
    assert "rewrote" in fixed.stdout and (out / "killed_0.mcap.damaged").exists()
    meta = read_metadata(out)
    assert meta.message_count == len(got) and meta.topics[0].message_count == len(got)
    assert meta.starting_time == got[0] and meta.duration == got[-1] - got[0]
    with Reader(out) as bag:  # another implementation reads the repaired bag
        assert [t for _, t, _ in bag.messages()] == got
    assert BagReader(out).warnings == []
