"""Durability of BagWriter without DDS: what a SIGKILL at any moment would leave on disk.

The writer hands each closed chunk to the OS; reading the file from another handle while the
writer is still open shows exactly what a killed process leaves. Time is a fake clock [s].
"""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.reader import make_reader

from ptos_servo.bag.errors import BagWriteError
from ptos_servo.bag.reader import BagReader, scan_records
from ptos_servo.bag.writer import MAX_CHUNK_DURATION, BagWriter

STRING = b"\x00\x01\x00\x00\x02\x00\x00\x00x\x00"  # CDR of std_msgs/String "x"


class FakeClock:
    """A settable monotonic clock [s]."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def on_disk(writer: BagWriter) -> list[int]:
    """log_time of every message a SIGKILL now would leave readable (complete chunks)."""
    return [m.log_time for m in scan_records(writer.path / f"{writer.path.name}_0.mcap").messages]


def open_writer(tmp_path: Path, clock: FakeClock, **options: object) -> BagWriter:
    writer = BagWriter(tmp_path / "bag", clock=clock, **options)  # type: ignore[arg-type]
    writer.add_topic("/s", "std_msgs/msg/String")
    return writer


def test_default_bound_is_below_a_quarter_second() -> None:
    assert 0 < MAX_CHUNK_DURATION <= 0.2


def test_a_write_closes_the_chunk_once_its_first_message_is_old(tmp_path: Path) -> None:
    clock = FakeClock()
    with open_writer(tmp_path, clock, max_chunk_duration=0.2) as writer:
        for i, now in enumerate((0.0, 0.1, 0.199)):
            clock.now = now
            writer.write("/s", STRING, i)
        assert on_disk(writer) == []  # 768 KiB chunk, 0.199 s old: still in memory
        clock.now = 0.2
        writer.write("/s", STRING, 3)
        assert on_disk(writer) == [0, 1, 2, 3]
        assert writer.flush_if_due() is None  # nothing waiting
        clock.now = 0.35
        writer.write("/s", STRING, 4)  # a new chunk, due at 0.55
        assert writer.flush_if_due() == pytest.approx(0.2)
        assert on_disk(writer) == [0, 1, 2, 3]


def test_a_quiet_topic_is_flushed_by_the_owners_call_when_due(tmp_path: Path) -> None:
    clock = FakeClock()
    with open_writer(tmp_path, clock, max_chunk_duration=0.2) as writer:
        clock.now = 10.0
        writer.write("/s", STRING, 7)
        clock.now = 10.05
        assert writer.flush_if_due() == pytest.approx(0.15)
        assert on_disk(writer) == []
        clock.now = 10.2
        assert writer.flush_if_due() is None
        assert on_disk(writer) == [7]


def test_a_chunk_closed_by_size_restarts_the_age(tmp_path: Path) -> None:
    clock = FakeClock()
    with open_writer(tmp_path, clock, chunk_size=400, max_chunk_duration=0.2) as writer:
        i = 0
        while not on_disk(writer):  # the chunk fills up at clock 0
            writer.write("/s", STRING, i)
            i += 1
        assert on_disk(writer) == list(range(i))
        clock.now = 0.15
        writer.write("/s", STRING, i)
        clock.now = 0.3
        assert writer.flush_if_due() == pytest.approx(0.05)  # due 0.2 s after 0.15, not 0
        clock.now = 0.35
        assert writer.flush_if_due() is None and on_disk(writer) == list(range(i + 1))


def test_zero_closes_chunks_by_size_only(tmp_path: Path) -> None:
    clock = FakeClock()
    with open_writer(tmp_path, clock, max_chunk_duration=0.0) as writer:
        for i in range(100):
            clock.now = float(i)
            writer.write("/s", STRING, i)
        assert writer.flush_if_due() is None and on_disk(writer) == []
    assert [m.log_time for m in BagReader(tmp_path / "bag").messages()] == list(range(100))


@pytest.mark.parametrize("value", [-0.1, float("inf"), float("nan")])
def test_bad_max_chunk_duration(tmp_path: Path, value: float) -> None:
    with pytest.raises(BagWriteError, match="max_chunk_duration"):
        BagWriter(tmp_path / "bag", max_chunk_duration=value)


def test_time_closed_chunks_make_a_valid_rosbag2_bag(tmp_path: Path) -> None:
    """1024 messages 1/128 s apart on the clock, 0.25 s chunks: the message written when the
    first is 0.25 s old closes the chunk, so 31 chunks of 33 messages and one of 1 (binary
    fractions: exact in floating point); rosbags reads every message."""
    from rosbags.rosbag2 import Reader

    clock = FakeClock()
    with open_writer(tmp_path, clock, max_chunk_duration=0.25) as writer:
        for i in range(1024):
            clock.now = i / 128
            writer.write("/s", STRING, 1_000_000 * (i + 1))
    with open(tmp_path / "bag" / "bag_0.mcap", "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and len(summary.chunk_indexes) == 32
    spans = [c.message_end_time - c.message_start_time for c in summary.chunk_indexes]
    assert spans == [32_000_000] * 31 + [0]
    with Reader(tmp_path / "bag") as bag:
        assert [t for _, t, _ in bag.messages()] == [1_000_000 * (i + 1) for i in range(1024)]
