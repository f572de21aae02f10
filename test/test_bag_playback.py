"""Playback schedule: rate scaling, start offset, /clock ticks (closed forms)."""

from __future__ import annotations

from pathlib import Path

import pytest

from ptos_servo.bag.playback import playback_schedule
from ptos_servo.bag.reader import BagReader
from ptos_servo.bag.writer import BagWriter
from ptos_servo.errors import ParameterError

T0 = 5_000_000_000
LOG_TIMES = [T0 + int(1e9 * t) for t in (0.0, 0.1, 0.25, 0.5, 1.0)]


@pytest.fixture
def reader(tmp_path: Path) -> BagReader:
    with BagWriter(tmp_path / "b") as writer:
        writer.add_topic("/a", "std_msgs/msg/Float64")
        writer.add_topic("/b", "std_msgs/msg/Float64")
        for k, log_time in enumerate(LOG_TIMES):
            writer.write("/a" if k % 2 == 0 else "/b", bytes(12), log_time)
    return BagReader(tmp_path / "b")


@pytest.mark.parametrize("rate", [0.5, 1.0, 4.0])
def test_rate_scales_the_recorded_intervals(reader: BagReader, rate: float) -> None:
    events = list(playback_schedule(reader, rate=rate))
    assert [e.at for e in events] == pytest.approx(
        [(t - T0) * 1e-9 / rate for t in LOG_TIMES], abs=1e-12)


def test_topics_and_start_offset(reader: BagReader) -> None:
    events = list(playback_schedule(reader, topics=["/a"], start_offset=0.2))
    assert [e.message.log_time for e in events] == [LOG_TIMES[2], LOG_TIMES[4]]
    assert [e.at for e in events] == pytest.approx([0.05, 0.8], abs=1e-12)


def test_clock_ticks_carry_bag_time(reader: BagReader) -> None:
    events = list(playback_schedule(reader, rate=2.0, clock_hz=40.0))
    ticks = [e for e in events if e.message is None]
    # 1 s of bag at rate 2 = 0.5 s of wall time: ticks at 0, 25 ms, ... 500 ms
    assert len(ticks) == 21
    assert [e.at for e in ticks] == pytest.approx([k / 40 for k in range(21)], abs=1e-12)
    assert [e.bag_time for e in ticks] == [T0 + k * 50_000_000 for k in range(21)]
    assert [e.at for e in events] == sorted(e.at for e in events)


@pytest.mark.parametrize("kwargs", [{"rate": 0.0}, {"rate": float("nan")},
                                    {"start_offset": -1.0}, {"clock_hz": -5.0}])
def test_bad_parameters(reader: BagReader, kwargs: dict[str, float]) -> None:
    with pytest.raises(ParameterError, match=next(iter(kwargs))):
        list(playback_schedule(reader, **kwargs))
