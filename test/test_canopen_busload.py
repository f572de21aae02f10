"""The CANopen cycle's bus load against the frame formula counted by hand (ISO 11898-1
classical frame, worst-case bit stuffing)."""

from __future__ import annotations

import pytest

canopen = pytest.importorskip("canopen")

from ptos_servo.canopen.busload import cycle_load, frame_bits, largest_fit  # noqa: E402
from ptos_servo.canopen.settings import MasterSettings  # noqa: E402
from ptos_sim.canopen import EDS_PATH  # noqa: E402

OD = canopen.import_od(str(EDS_PATH))


def _bits(index: int) -> int:
    return len(OD[index])


def test_frame_bits_by_hand():
    # 47 + 8 n without stuffing; the worst case adds floor((34 + 8 n - 1) / 4)
    assert frame_bits(0, stuffing=False) == 47 and frame_bits(0) == 47 + 8
    assert frame_bits(8, stuffing=False) == 111 and frame_bits(8) == 111 + 24
    assert frame_bits(4) == 79 + 16
    with pytest.raises(ValueError):
        frame_bits(9)


def test_cycle_of_six_drives_by_hand():
    s = MasterSettings(T=0.002, bitrate=1_000_000, heartbeat_period=0.05)
    load = cycle_load(6, s, _bits)
    # SYNC 55 + 6 x (TPDO1 8 bytes 135 + RPDO 4 bytes 95) + 7 heartbeats x 0.04 x 65 (1 byte)
    assert load.bits_worst == pytest.approx(55 + 6 * (135 + 95) + 7 * 0.04 * 65)
    assert load.bits_nominal == pytest.approx(47 + 6 * (111 + 79) + 7 * 0.04 * 55)
    assert load.frames == pytest.approx(1 + 12 + 0.28)
    assert load.load_worst == pytest.approx(load.bits_worst / 2000.0)
    # the largest N: 55 + N (230 + 0.04 x 65) + 0.04 x 65 <= 2000
    assert largest_fit(s, _bits) == 8
    assert largest_fit(MasterSettings(map_velocity=True), _bits) == 5  # + TPDO2 (5 bytes) 105
