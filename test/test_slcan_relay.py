"""The slcan relay (test equipment: a CAN bus between processes over pseudo-terminals): frames
both ways between two python-can ``slcan`` buses in two processes, every one of them, in
order, each within a bounded time; adapter commands not relayed; a port nobody reads does
not stall the others."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time

import pytest

from slcan_relay import SlcanRelay

can = pytest.importorskip("can")
pytest.importorskip("serial")

FRAMES = 200
#: Bound on one frame's round trip through the relay and an echoing process [s] (measured
#: median 0.4 ms here; the bound allows a loaded machine)
ROUND_TRIP_LIMIT = 2.0

ECHO = textwrap.dedent("""
    import sys, can
    bus = can.Bus(interface="slcan", channel=sys.argv[1], sleep_after_open=0)
    print("ready", flush=True)
    try:
        while True:
            msg = bus.recv(timeout=5.0)
            if msg is None:
                break
            if msg.arbitration_id == 0x7FF:
                break
            # the answer: id + 1, the data reversed
            bus.send(can.Message(arbitration_id=msg.arbitration_id + 1, is_extended_id=False,
                                 data=bytes(reversed(msg.data))))
    finally:
        bus.shutdown()
""")


def _bus(port):
    return can.Bus(interface="slcan", channel=port, sleep_after_open=0)


def test_frames_both_ways_between_processes():
    with SlcanRelay(2) as relay:
        echo = subprocess.Popen([sys.executable, "-c", ECHO, relay.ports[1]],
                                stdout=subprocess.PIPE, text=True)
        try:
            assert echo.stdout.readline().strip() == "ready"
            bus = _bus(relay.ports[0])
            try:
                trips = []
                for k in range(FRAMES):
                    data = bytes([k & 0xFF, (k >> 8) & 0xFF, 0xA5, 0x5A, 1, 2, 3, k % 7])[:1 + k % 8]
                    sent = time.monotonic()
                    bus.send(can.Message(arbitration_id=0x180 + (k % 16) * 2, is_extended_id=False,
                                         data=data))
                    answer = bus.recv(timeout=ROUND_TRIP_LIMIT)
                    assert answer is not None, f"frame {k}: no answer within {ROUND_TRIP_LIMIT} s"
                    trips.append(time.monotonic() - sent)
                    assert answer.arbitration_id == 0x181 + (k % 16) * 2
                    assert bytes(answer.data) == bytes(reversed(data))
                bus.send(can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b""))
                assert echo.wait(timeout=10) == 0
            finally:
                bus.shutdown()
            assert relay.frames == 2 * FRAMES + 1  # each frame once, none echoed to its sender
            assert relay.dropped >= 2  # the adapters' open/close commands, not relayed
            print(f"round trip median {sorted(trips)[FRAMES // 2] * 1e3:.2f} ms")
        finally:
            echo.kill()
            echo.wait(timeout=5)


def test_a_port_nobody_reads_does_not_stall_the_bus():
    with SlcanRelay(3, pending_limit=4096) as relay:
        a, b = _bus(relay.ports[0]), _bus(relay.ports[1])  # port 2: nobody
        try:
            for k in range(3000):  # ~40 kB to the unread port: beyond what it keeps (the
                # terminal's ~20 kB and the relay's 4 kB)
                a.send(can.Message(arbitration_id=0x200, is_extended_id=False,
                                   data=k.to_bytes(4, "little")))
                got = b.recv(timeout=ROUND_TRIP_LIMIT)
                assert got is not None and int.from_bytes(got.data, "little") == k
            assert relay.lost > 0
        finally:
            a.shutdown()
            b.shutdown()
