"""A master and emulated drives on a python-can virtual bus of the test's own (helpers)."""

from __future__ import annotations

import threading
import time
import uuid
from dataclasses import replace

from ptos_servo.canopen.cycle import Cycle
from ptos_servo.canopen.master import CanopenMaster
from ptos_servo.canopen.settings import MasterSettings, drive_specs
from ptos_sim.canopen import EDS_PATH
from ptos_sim.canopen.bus import EmulatedBus

#: every wait of these tests is bounded by this [s]
BOUND = 5.0


class Rig:
    """Emulated drives and a master on one virtual channel; SYNC produced by the test
    (:meth:`step`) once started, so each cycle is one call; the drives' own clocks only
    where the test calls their ``watch``."""

    def __init__(self, node_ids=(1,), joints=(), shared: bool = True, interface: str = "virtual",
                 channel: str | None = None, **settings) -> None:
        channel = channel or f"test-{uuid.uuid4().hex}"
        # lockstep: the master's wall-time bounds (a state change, a command's age at a SYNC)
        # far beyond a loaded machine's stall, so that only the SYNCs sent here decide
        base = MasterSettings(can_interface=interface, can_channel=channel, emulate=True,
                              sdo_timeout=0.1, step_timeout=BOUND, command_timeout=2 * BOUND)
        self.settings = replace(base, **settings)
        self.bus = EmulatedBus(interface, channel, list(node_ids), watch_interval=0,
                               wall_time=False)
        self.shared = shared  # the drives on the master's network object (as the node runs them)
        self.cycles: list[Cycle] = []
        self.lines: list[str] = []
        self.master = CanopenMaster(self.settings, drive_specs(list(node_ids), list(joints)),
                                    EDS_PATH, report=self.lines.append, on_cycle=self._on_cycle)

    def _on_cycle(self, cycle: Cycle) -> None:
        self.cycles.append(cycle)

    def start(self, manual_sync: bool = True) -> "Rig":
        """Drives booted, the master's start-up (SYNC running until it is done), then the
        SYNC producer stopped for :meth:`step`."""
        if self.shared:
            self.master.connect()
            self.bus.start(self.master.network)
        else:
            self.bus.start()
        self.master.start()
        if manual_sync:
            self.master.sync.stop()
            self.quiet()
        return self

    def quiet(self, gap: float = 0.02) -> None:
        """Wait until no cycle came for ``gap`` [s] (the last periodic SYNC answered)."""
        deadline = time.monotonic() + BOUND
        seen = -1
        while len(self.cycles) != seen and time.monotonic() < deadline:
            seen = len(self.cycles)
            time.sleep(gap)

    def step(self, n: int = 1) -> Cycle | None:
        """Send ``n`` SYNCs, each once every drive's TPDO answered the previous one; the
        last cycle handed on (None: none yet)."""
        drives = list(self.master.drives.values())
        for _ in range(n):
            before = [d.tpdos for d in drives]
            self.master.network.sync.transmit()
            deadline = time.monotonic() + BOUND
            while any(d.tpdos == b for d, b in zip(drives, before)):
                if time.monotonic() > deadline:
                    raise AssertionError("no TPDO answered the SYNC")
                time.sleep(0.0002)
        return self.cycles[-1] if self.cycles else None

    def during(self, call, steps: int = 300):
        """Run the blocking ``call()`` (enable, quick stop, recover) in a thread while
        sending SYNCs, at most ``steps``; its result."""
        out: list = []
        thread = threading.Thread(target=lambda: out.append(call()), daemon=True)
        thread.start()
        for _ in range(steps):
            if not thread.is_alive():
                break
            self.step()
        thread.join(BOUND)
        assert out, "the call did not return"
        return out[0]

    def stop(self) -> None:
        try:
            self.bus.stop()
        finally:
            if self.master.network.bus is not None:
                self.master.stop()
