"""The master dies, the drive lives on: ``ptos canopen-drive`` runs the emulated CiA 402 drive
as a process of its own on a CAN bus between processes (python-can slcan over the relay's
pseudo-terminals, test equipment); the project's CANopen master in another process brings it
up (heartbeat consumer 0x1016 of the master, abort connection 0x6007 = quick stop), enables
it and spins the motor; SIGKILLed, it sends no more heartbeat, and the drive itself brakes
the motor to rest (EMCY 0x8130, QUICK STOP ACTIVE, then SWITCH ON DISABLED at rest)."""

from __future__ import annotations

import re
import signal
import sys
import textwrap
import time

import pytest

from ptos_servo.processes import ptos_argv
from ptos_sim.canopen.drive import AT_REST
from ros_helpers import wait_for_line
from slcan_relay import SlcanRelay

pytest.importorskip("can")
pytest.importorskip("serial")

#: the master's heartbeat and its consumer time in the drive [s] (long enough that a loaded
#: machine's stall of the live master is no loss)
HEARTBEAT, CONSUMER_TIME = 0.05, 1.0
#: the drive's status lines' period [s]
STATUS = 0.01
#: every wait is bounded by this [s]
BOUND = 30.0
#: a speed that is motion [rad/s] (the spin-up reaches ~60 rad/s, then coasts)
MOVING = 5.0

MASTER = textwrap.dedent(f"""
    import sys, time
    from ptos_servo.canopen.master import CanopenMaster
    from ptos_servo.canopen.settings import MasterSettings, drive_specs
    from ptos_sim.canopen import EDS_PATH
    settings = MasterSettings(can_interface="slcan", can_channel=sys.argv[1], T=0.002,
                              heartbeat_period={HEARTBEAT}, heartbeat_timeout={CONSUMER_TIME},
                              sdo_timeout=1.0, step_timeout=10.0, command_timeout=1.0)
    master = CanopenMaster(settings, drive_specs([1], ["j1"]), EDS_PATH,
                           report=lambda line: print("master:", line, flush=True))
    master.start()
    print("enabled:", master.enable(timeout=10.0), flush=True)
    end = time.monotonic() + 0.2
    while time.monotonic() < end:  # spin up at 0.3 A, then coast at 0 A
        master.command({{"j1": 0.3}}, 0)
        time.sleep(0.002)
    master.command({{"j1": 0.0}}, 0)
    print("spinning", flush=True)
    time.sleep(600)
""")

LINE = re.compile(r"t=(?P<t>[\d.]+) drive 1: (?P<state>[A-Z ]+); speed (?P<speed>[-\d.]+) rad/s.*"
                  r"heartbeat_lost (?P<lost>\w+); syncs (?P<syncs>\d+); emcy (?P<emcy>\S+)")


def _status(child):
    return [m.groupdict() for m in map(LINE.match, child.log_path.read_text(errors="replace").splitlines())
            if m is not None]


@pytest.mark.timeout(120)
def test_sigkilled_master_leaves_the_drive_braking_itself_to_rest(processes) -> None:
    with SlcanRelay(2) as relay:
        drive = processes.start("drive", ptos_argv(
            "canopen-drive", "--interface", "slcan", "--channel", relay.ports[1],
            "--node-ids", "1", "--bus-option", "sleep_after_open=0",
            "--status-period", str(STATUS)))
        wait_for_line(drive, lambda line: line.startswith("ready"), BOUND, "ready")
        master = processes.start("master", [sys.executable, "-c", MASTER, relay.ports[0]])
        wait_for_line(master, lambda line: line == "enabled: None", BOUND, "the drive enabled")
        wait_for_line(master, lambda line: line == "spinning", BOUND, "the motor spun up")
        deadline = time.monotonic() + BOUND
        while not any(s["state"] == "OPERATION ENABLED" and abs(float(s["speed"])) > MOVING
                      for s in _status(drive)):
            assert time.monotonic() < deadline, "the drive never ran the motor at speed"
            time.sleep(0.02)
        master.popen.send_signal(signal.SIGKILL)
        master.popen.wait(timeout=5)
        killed = time.time()
        deadline = time.monotonic() + BOUND
        while not any(s["state"] == "SWITCH ON DISABLED" and float(s["t"]) > killed
                      for s in _status(drive)):
            assert drive.running, drive.log_path.read_text()
            assert time.monotonic() < deadline, "the drive did not stop by itself"
            time.sleep(0.05)
        after = [s for s in _status(drive) if float(s["t"]) > killed]
        speed_at_kill = abs(float(after[0]["speed"]))
        assert speed_at_kill > MOVING  # it was moving when the master died
        lost = next(s for s in after if s["lost"] == "True")
        assert "0x8130" in lost["emcy"]  # EMCY heartbeat lost
        assert float(lost["t"]) - killed < CONSUMER_TIME + 1.0  # s: the consumer's reaction
        assert any(s["state"] == "QUICK STOP ACTIVE" for s in after)  # braked, not cut off
        rest = next(s for s in after if s["state"] == "SWITCH ON DISABLED")
        assert abs(float(rest["speed"])) < AT_REST  # rad/s: at rest, as the drive ends its quick stop
        # and it stays there with no SYNC coming: braked on its own clock, not by a master
        deadline = time.monotonic() + BOUND
        while not any(float(s["t"]) > float(rest["t"]) + 0.4 for s in _status(drive)):
            assert time.monotonic() < deadline, "no status 0.4 s after the rest"
            time.sleep(0.05)
        later = [s for s in _status(drive) if float(s["t"]) > float(rest["t"]) + 0.2]
        assert {s["syncs"] for s in later} == {later[0]["syncs"]}
        assert all(s["state"] == "SWITCH ON DISABLED" and abs(float(s["speed"])) < AT_REST for s in later)
        print(f"speed at kill {speed_at_kill:.1f} rad/s; heartbeat lost after "
              f"{float(lost['t']) - killed:.3f} s; at rest after {float(rest['t']) - killed:.3f} s")
