"""``ptos canopen-drive``: emulated CiA 402 drives as a process of their own on a CAN bus.

Runs :class:`ptos_sim.canopen.bus.EmulatedBus` -- the project's PMSM behind a python-canopen
``LocalNode`` per drive, SYNC-driven, with its heartbeat producer and consumer and its own
clock -- on any python-can interface and channel, until SIGINT/SIGTERM. Where the master
runs in another process (``--interface socketcan --channel can0``, or ``slcan`` over a
serial line), a master that dies leaves the drives running as real ones would: their
heartbeat consumer (0x1016) sees the master's heartbeat stop and takes the abort-connection
reaction 0x6007 the master configured (3: quick stop, braked to rest on the drive's own
clock). ``--status-period`` prints a line per drive at that period (state, speed, position,
current reference, heartbeat, EMCY codes sent), for tests and for watching a drive.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

#: longest time the drives take to leave the bus at the end [s]
STOP_BOUND = 2.0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "canopen-drive", help="run emulated CiA 402 drives (PMSM) as a process on a CAN bus",
        description="Emulated CiA 402 drives in cyclic synchronous torque mode around the "
                    "project's PMSM, on a python-can interface/channel, until SIGINT/SIGTERM.")
    parser.add_argument("--interface", default="socketcan",
                        help="python-can interface: socketcan, slcan, virtual, ... (default socketcan)")
    parser.add_argument("--channel", default="can0", help="python-can channel (default can0)")
    parser.add_argument("--node-ids", type=int, nargs="+", default=[1], metavar="ID",
                        help="the drives' CANopen node ids, 1 ... 127 (default 1)")
    parser.add_argument("--bitrate", type=int, default=1_000_000, help="bit/s (default 1000000)")
    parser.add_argument("--bus-option", action="append", default=[], metavar="KEY=VALUE",
                        help="a keyword of the python-can bus (repeatable), e.g. "
                             "sleep_after_open=0 for slcan")
    parser.add_argument("--status-period", type=float, default=0.0, metavar="S",
                        help="print each drive's status every S seconds (default 0: never)")
    parser.set_defaults(handler=run)


def bus_options(pairs: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` strings as keywords: integers, floats and true/false converted."""
    from ptos_servo.errors import ParameterError

    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key:
            raise ParameterError(f"--bus-option {pair!r}: KEY=VALUE expected")
        value: Any = text
        if text.lower() in ("true", "false"):
            value = text.lower() == "true"
        else:
            for kind in (int, float):
                try:
                    value = kind(text)
                    break
                except ValueError:
                    continue
        out[key] = value
    return out


def status_line(drive: Any, now: float) -> str:
    """One drive's status (SI units) at wall time ``now`` [s]."""
    with drive.lock:
        emcy = ",".join(f"0x{c:04X}" for c in drive.emcy_sent) or "none"
        return (f"t={now:.4f} drive {drive.node_id}: {drive.device.state}; speed "
                f"{drive.plant.speed:.4f} rad/s; position {drive.plant.position:.5f} rad; "
                f"iq_ref {drive.iq_ref:.4f} A; heartbeat_lost {drive.heartbeat_lost}; "
                f"syncs {drive.syncs}; emcy {emcy}")


def run(args: argparse.Namespace) -> int:
    from ptos_servo.canopen.settings import drive_specs
    from ptos_servo.errors import ParameterError
    from ptos_servo.nodes.runtime import stop_requested
    from ptos_sim.canopen.bus import EmulatedBus

    drive_specs(args.node_ids, [])  # the ids checked (1 ... 127, unique)
    if args.status_period < 0.0:
        raise ParameterError(f"--status-period = {args.status_period}: must be >= 0")
    options = bus_options(args.bus_option)
    if args.interface not in ("virtual", "socketcan"):
        options.setdefault("bitrate", args.bitrate)
    with stop_requested() as stop:
        bus = EmulatedBus(args.interface, args.channel, args.node_ids, **options)
        bus.start()
        try:
            print(f"ready: drives {args.node_ids} on {args.interface} {args.channel}", flush=True)
            period = args.status_period
            while not stop.wait(period if period > 0.0 else 0.5):
                if period > 0.0:
                    now = time.time()
                    for drive in bus.drives:
                        print(status_line(drive, now), flush=True)
        finally:
            bus.stop()
    print("stopped", flush=True)
    return 0
