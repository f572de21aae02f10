"""Several emulated CiA 402 drives on one bus, one master, one axis group for all of them, in
lockstep (the test sends each SYNC once the last cycle's commands are out): every sample of
every drive answered on time, every axis closed to its target like the offline loop of the
same PMSM a period late (the synchronous RPDO acts at the next SYNC)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

pytest.importorskip("canopen")

from canopen_bus import BOUND, Rig  # noqa: E402

from ptos_servo.closedloop.simulate import simulate  # noqa: E402
from ptos_servo.core.metrics import settling_time  # noqa: E402
from ptos_servo.core.params import PtosParams  # noqa: E402
from ptos_servo.drive.axes import AxisGroup  # noqa: E402
from ptos_servo.paramfile import node_section  # noqa: E402
from ptos_servo.supervision import SupervisionParams  # noqa: E402
from ptos_sim.delayed import DelayedCommand  # noqa: E402
from ptos_sim.pmsm import PmsmPlant  # noqa: E402

T = 0.002
CYCLES = 150  # 0.3 s: each move settles in about 0.08 s
CONFIG = Path(__file__).resolve().parent.parent / "config"
#: the controller facing the emulated PMSM drive over the bus: the drive model of the PMSM
#: runs with the bus's delay (config/ptos_pmsm_drive.yaml, config/canopen.yaml)
PARAMS = PtosParams.from_mapping({**node_section(CONFIG / "ptos_pmsm_drive.yaml", "controller"),
                                  **node_section(CONFIG / "canopen.yaml", "controller")})


def _target(k: int) -> float:
    return 0.5 + 0.25 * k  # rad, a different move per axis


@pytest.fixture(scope="module")
def offline():
    """Settling time of each target on the PMSM a period late, offline (the same controller)."""
    out = {}
    for k in range(6):
        plant = DelayedCommand(PmsmPlant(), T)
        plant.reset()
        trace = simulate(PARAMS, plant, _target(k), CYCLES * T)
        # the encoder's reading, as the drive reports it (0x6064): a move whose overshoot
        # grazes the 2 % band settles at another instant by the true angle
        out[k] = settling_time(trace.t, trace.y_meas, _target(k), 0.0)
    return out


@pytest.mark.timeout(120)
@pytest.mark.parametrize("drives", [1, 2, 4, 6])
def test_every_sample_of_every_drive_answered_in_lockstep(drives, offline) -> None:
    ids = list(range(1, drives + 1))
    joints = [f"j{i}" for i in ids]
    # the master's command timeout and its bound of a state change are wall time: far beyond
    # a loaded machine's stall here, so that each cycle's command is the one that acts and
    # the enabling (one controlword a SYNC) is not cut short (lockstep)
    rig = Rig(ids, joints, command_timeout=10.0, step_timeout=BOUND).start()
    try:
        assert rig.during(rig.master.enable, steps=2000) is None
        rig.quiet()  # the enabling's last cycle handed on
        group = AxisGroup(joints, PARAMS, SupervisionParams(), 0.0)
        for k, joint in enumerate(joints):
            group.loops[joint].setpoint(_target(k), 0.0)
        book = rig.master.book
        on_time0 = book.on_time
        positions = {j: [] for j in joints}
        for k in range(CYCLES):
            handed = len(rig.cycles)
            rig.step()
            deadline = time.monotonic() + BOUND
            while len(rig.cycles) == handed:  # the cycle handed on by the master's reader
                assert time.monotonic() < deadline, f"cycle {k} not handed on"
                time.sleep(0.0002)
            cycle = rig.cycles[-1]
            assert len(rig.cycles) == handed + 1 and cycle.stamp_ns == book.newest.stamp_ns
            assert sorted(cycle.samples) == sorted(joints)  # every drive's sample
            names = list(cycle.samples)
            outputs = group.on_message(names, [cycle.samples[j].position for j in names],
                                       k * T, k * T)
            assert len(outputs) == drives and all(o.fault_bits == 0 for _, o in outputs)
            assert rig.master.command({j: o.u_applied for j, o in outputs}, cycle.stamp_ns) == "on_time"
            for j in names:
                positions[j].append(cycle.samples[j].position)
        assert book.on_time - on_time0 == CYCLES  # every sample answered before the next SYNC
        t = [k * T for k in range(CYCLES)]
        for k, joint in enumerate(joints):
            settled = settling_time(t, positions[joint], _target(k), positions[joint][0])
            # the bus's rounding of the torque set-point (per mille of the rated torque) and its
            # encoder counts: within 3 % of the offline loop of the same delayed PMSM
            assert settled == pytest.approx(offline[k], rel=0.03), (joint, settled, offline[k])
            assert abs(positions[joint][-1] - _target(k)) < 0.01 * _target(k)
    finally:
        rig.stop()
