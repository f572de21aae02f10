"""The CANopen master and the emulated CiA 402 drive, pure layers (no ROS).

Units and names against their definitions, the drive's state machine, the cycle
bookkeeping, and master + drive over python-can's virtual bus with the SYNCs sent by the
test, one at a time (each cycle deterministic: the drive integrates exactly T per SYNC).
"""

from __future__ import annotations

import math

import pytest

from canopen_bus import Rig
from ptos_servo.canopen import profile as p
from ptos_servo.canopen.cycle import CycleBook, JointSample
from ptos_servo.canopen.startup import StartupError
from ptos_servo.canopen.units import DriveUnits, TorqueSetpoints, counts_per_rev_of
from ptos_sim.canopen.device import DeviceStateMachine
from ptos_sim.canopen.drive import REST_SPEED

T = 0.002


# --- names, units, states ----------------------------------------------------------------------
def test_emcy_codes_are_named_from_the_cia_ranges() -> None:
    assert p.emcy_name(0x2310) == "continuous over-current"
    assert p.emcy_name(0x3220) == "DC link under-voltage"
    assert p.emcy_name(0x4312) == "excess drive (motor) temperature"
    assert p.emcy_name(0x7305) == "incremental encoder 1 fault"
    assert p.emcy_name(0x8130) == "heartbeat / life guard error"
    assert p.emcy_name(0x6100) == "device software"  # python-canopen's coarse class
    assert p.describe_emcy(0x2310) == "EMCY 0x2310 (continuous over-current)"
    assert "0x06090030" in p.describe_abort(0x06090030)
    assert "Value range" in p.describe_abort(0x06090030)


def test_units_convert_both_ways_and_count_the_rounding() -> None:
    assert counts_per_rev_of(10000, 1, 3, 1) == 30000.0
    units = DriveUnits(10000.0, 0.641, 0.712)
    assert units.position(2500) == pytest.approx(math.pi / 2, rel=1e-12)
    assert units.counts(math.pi / 2 + 1e-9) == 2500
    assert units.current(1000) == pytest.approx(0.641 / 0.712, rel=1e-12)
    assert units.effort(-500) == pytest.approx(-0.3205, rel=1e-12)
    setpoints = TorqueSetpoints(units)
    assert setpoints(1.0) == round(1000 * 0.712 / 0.641)
    assert 0.0 < setpoints.largest_rounding <= units.amps_per_permille / 2
    assert setpoints(1e6) == 32767 and setpoints.saturated == 1
    assert units.max_torque(2.7) == math.floor(2.7 * 0.712 / 0.641 * 1000)


def test_statusword_and_controlword_paths() -> None:
    for state in (p.SWITCH_ON_DISABLED, p.OPERATION_ENABLED, p.QUICK_STOP_ACTIVE, p.FAULT):
        assert p.state_of(p.statusword_of(state)) == state
    path, state = [], p.SWITCH_ON_DISABLED
    device = DeviceStateMachine()
    while (cw := p.next_command(state, p.OPERATION_ENABLED)) is not None:
        state = device.controlword(cw)
        path.append(state)
    assert path == ["READY TO SWITCH ON", "SWITCHED ON", p.OPERATION_ENABLED]
    assert device.controlword(p.CW["QUICK STOP ACTIVE"]) == p.QUICK_STOP_ACTIVE


def test_the_drive_state_machine_faults_and_resets_on_a_rising_edge() -> None:
    device = DeviceStateMachine()
    device.controlword(0x06)
    device.controlword(0x0F)
    assert device.state == p.OPERATION_ENABLED and device.torque_on
    device.fault()
    assert device.state == p.FAULT_REACTION_ACTIVE and not device.torque_on
    device.reacted()
    assert device.controlword(0x0F) == p.FAULT  # no command leaves FAULT
    device.fault_persists = True
    assert device.controlword(0x80) == p.FAULT  # the cause persists
    device.fault_persists = False
    assert device.controlword(0x80) == p.FAULT  # bit 7 still high: no rising edge
    device.controlword(0x00)
    assert device.controlword(0x80) == p.SWITCH_ON_DISABLED


def test_the_cycle_book_pairs_late_answers_and_counts_missing() -> None:
    book = CycleBook(["a", "b"])
    sample = JointSample(0.0, 0x27)
    book.sync(500)
    book.sample("a", sample)
    assert book.sample("b", sample).stamp_ns == 500
    book.sync(1000)
    assert book.sample("a", sample) is None
    book.sync(2000)  # b answers SYNC 1000 after SYNC 2000 was sent: still that one's sample
    done = book.sample("b", sample)
    assert done is not None and done.stamp_ns == 1000
    assert book.command(1000) == "late" and book.command(2000) == "on_time"
    assert book.command(5) == "unknown"
    assert book.sample("a", sample) is None and book.sample("b", sample).stamp_ns == 2000
    book.sync(3000)
    book.sample("a", sample)   # b misses cycle 3
    book.sync(4000)
    partial = book.sync(5000)  # cycle 3 closes with a only
    assert partial is not None and set(partial.samples) == {"a"}
    assert book.missing == {"a": 0, "b": 1} and book.missing_run["b"] == 1
    assert book.published == 4 and book.on_time == 1


# --- master and drive on the virtual bus ----------------------------------------------------------
@pytest.fixture
def rig():
    made: list[Rig] = []

    def make(*args, **kwargs) -> Rig:
        made.append(Rig(*args, **kwargs))
        return made[-1]

    yield make
    for r in made:
        r.stop()


@pytest.mark.timeout(30)
def test_start_up_is_reported_step_by_step_and_maps_the_pdos(rig) -> None:
    r = rig((3,), ("j3",)).start()
    steps = [line for line in r.lines if ": step " in line]
    assert [s.split(": ", 2)[2] for s in steps][:3] == [
        "NMT pre-operational", "device type 0x1000", "supported drive modes 0x6502"]
    assert all(line.startswith("drive 3 (j3)") for line in steps)
    drive = r.bus[3]
    assert [v.index for v in drive.node.tpdo[1]] == [0x6041, 0x6064, 0x6077]
    assert [v.index for v in drive.node.rpdo[1]] == [0x6040, 0x6071]
    assert drive.node.tpdo[1].trans_type == 1 and not drive.node.tpdo[2].enabled
    assert drive.node.sdo[0x6007].raw == 3 and drive.mode == 10
    assert drive.node.sdo[0x1016][1].raw == 127 << 16 | 200
    assert drive._period == pytest.approx(T)
    setup = r.master.drives[3].setup
    assert setup.units.counts_per_rev == 10000 and setup.units.rated_torque == pytest.approx(0.641)
    assert drive.device.state == p.SWITCH_ON_DISABLED  # started, not enabled: no motion


@pytest.mark.timeout(30)
@pytest.mark.parametrize("shared", [True, False], ids=["one-network", "two-ends"])
def test_a_torque_command_acts_one_sync_after_its_sample(rig, shared) -> None:
    r = rig((1,), ("j",), shared=shared).start()
    assert r.master.enable(timeout=0) is not None  # bounded: not there without SYNCs
    assert r.during(r.master.enable) is None
    assert r.master.drives[1].state == p.OPERATION_ENABLED
    first = r.step()
    r.master.command({"j": 1.0}, first.stamp_ns)
    assert r.master.book.on_time == 1
    second = r.step()   # the sample of the SYNC at which the command starts to act
    assert second.samples["j"].position == first.samples["j"].position
    third = r.step()    # one period of 1 A: theta = b i T^2 / 2 (the current loop lags it)
    moved = third.samples["j"].position - first.samples["j"].position
    assert 0.0 < moved < 1120.0 * 1.0 * T**2 / 2 + 2 * math.pi / 10000
    assert r.bus[1].iq_ref == pytest.approx(r.master.drives[1].setup.units.current(1111))
    r.step(4)
    assert r.bus[1].plant.speed > 0.5 * 1120.0 * 5 * T  # accelerating under 1 A
    assert r.during(r.master.quick_stop) is None
    assert r.bus[1].device.state == p.SWITCH_ON_DISABLED
    assert abs(r.bus[1].plant.speed) < REST_SPEED


@pytest.mark.timeout(30)
def test_a_drive_that_does_not_answer_is_named_with_the_object(rig) -> None:
    r = rig((1, 9), ("j1", "j9"))  # no drive 9 on the bus
    r.bus.drives = [d for d in r.bus.drives if d.node_id == 1]
    with pytest.raises(StartupError, match=r"^drive 9 \(j9\): read 0x1000 \(device type\): no answer"):
        r.start()
    assert r.bus[1].device.state == p.SWITCH_ON_DISABLED


@pytest.mark.timeout(30)
def test_a_refused_mode_and_a_refused_mapping_name_the_abort_code(rig) -> None:
    from canopen.sdo import SdoAbortedError

    r = rig((2,), ("j",))

    def refuse_mode(index, subindex, od, data):
        if index == 0x6060:
            raise SdoAbortedError(0x06090030)

    r.bus[2].node._write_callbacks.insert(0, refuse_mode)
    with pytest.raises(StartupError) as err:
        r.start()
    message = str(err.value)
    assert message.startswith("drive 2 (j): write 0x6060 (modes of operation) = 10: SDO abort 0x06090030")
    assert "\n" not in message and message.endswith("no motion")

    r2 = rig((4,), ("k",))
    r2.bus[4].node.object_dictionary[0x6077].pdo_mappable = False
    with pytest.raises(StartupError, match=r"drive 4 \(k\): TPDO1 mapping 0x1A00 \(0x6041 \+ 0x6064 \+ "
                                           r"0x6077\) refused: SDO abort 0x06040041"):
        r2.start()


def _enabled(r: Rig) -> None:
    assert r.during(r.master.enable) is None
    assert all(d.state == p.OPERATION_ENABLED for d in r.master.drives.values())


@pytest.mark.timeout(30)
def test_an_injected_fault_latches_with_its_emcy_and_recovers(rig) -> None:
    r = rig((1, 2), ("a", "b")).start()
    _enabled(r)
    r.bus[2].inject("over_current", persists=True)
    cycle = r.step(2)
    reason = r.master.faults.of(2)
    assert "drive 2 (b): EMCY 0x2310 (continuous over-current)" in reason
    assert "fault bit set" in reason and r.master.drives[2].state == p.FAULT
    assert set(r.step().samples) == {"a"}  # the faulted joint is left out
    assert cycle is not None and not r.master.faults.of(1)
    why = r.during(lambda: r.master.recover(timeout=0.05))
    assert why.startswith("drive 2 (b): not its state before the fault")
    assert "fault reset refused (the cause persists)" in r.master.faults.of(2)
    r.bus[2].clear()
    assert r.during(r.master.recover) is None
    assert r.master.drives[2].state == p.OPERATION_ENABLED and not r.master.faults.describe()
    assert set(r.step().samples) == {"a", "b"}


@pytest.mark.timeout(30)
def test_a_drive_leaving_operation_enabled_by_itself_latches(rig) -> None:
    r = rig((1,), ("a",)).start()
    _enabled(r)
    r.bus[1].inject("disable")
    r.step(2)
    assert r.master.faults.of(1) == ("drive 1 (a): left OPERATION ENABLED by itself, "
                                     "now SWITCH ON DISABLED")


@pytest.mark.timeout(30)
def test_lost_heartbeats_and_a_stalled_sync_latch_in_the_master(rig) -> None:
    import time

    r = rig((1,), ("a",)).start()
    r.step()
    r.master.watch(time.time())
    assert not r.master.faults.describe() or "SYNC stalled" in r.master.faults.describe()
    r.bus[1].node.nmt.stop_heartbeat()
    later = time.time() + 1.0
    r.master.watch(later)
    assert r.master.faults.of(1) == "drive 1 (a): heartbeat lost (none within 0.2 s)"
    assert r.master.faults.bus.startswith("SYNC stalled: none for ")


@pytest.mark.timeout(30)
def test_the_drive_quick_stops_by_itself_when_the_master_is_gone(rig) -> None:
    r = rig((1,), ("a",)).start()
    _enabled(r)
    stamp = r.step().stamp_ns
    r.master.command({"a": 2.0}, stamp)
    r.step(10)
    drive = r.bus[1]
    assert drive.plant.speed > 5.0
    r.master._heartbeat.stop_heartbeat()  # the master is gone: no heartbeat, no SYNC
    seen = drive._master.timestamp
    now = seen + 0.1
    drive.watch(now)
    assert drive.device.state == p.OPERATION_ENABLED  # within the consumer time 0.2 s
    while now < seen + 1.0 and drive.device.state != p.SWITCH_ON_DISABLED:
        now += 0.01
        drive.watch(now)
    assert drive.heartbeat_lost and p.EMCY_HEARTBEAT in drive.emcy_sent
    assert drive.device.state == p.SWITCH_ON_DISABLED
    assert abs(drive.plant.speed) < REST_SPEED


def _socketcan_interface() -> str | None:
    from pathlib import Path

    names = sorted(p.name for p in Path("/sys/class/net").glob("*") if p.name.startswith(("vcan", "can")))
    return names[0] if names else None


@pytest.mark.timeout(30)
def test_master_and_drive_over_socketcan(rig) -> None:
    """The same start-up and cycle over SocketCAN (a vcan or can interface that is up)."""
    channel = _socketcan_interface()
    if channel is None:
        pytest.skip("needs SocketCAN: no can*/vcan* interface on this machine "
                    "(ip link add dev vcan0 type vcan && ip link set vcan0 up)")
    r = rig((5,), ("s",), shared=False, interface="socketcan", channel=channel).start()
    assert r.during(r.master.enable) is None
    first = r.step()
    r.master.command({"s": 1.0}, first.stamp_ns)
    r.step(3)
    assert r.bus[5].plant.speed > 0.0


@pytest.mark.timeout(60)
def test_the_fault_campaign_over_canopen_passes(tmp_path) -> None:
    """``ptos demo --only canopen``: every case latches, takes the torque off within the
    bound, and the cases that must brake end at rest (real time, one bus per case)."""
    import json

    from ptos_servo.demo.canopen_faults import CASES, run_campaign

    results = run_campaign(tmp_path, progress=lambda line: None)
    failed = [f"{r.case.name}: {r.why}" for r in results if not r.passed]
    assert not failed
    assert [r.case.name for r in results] == [c.name for c in CASES]
    by_name = {r.case.name: r for r in results}
    assert "drive 1 (rotor): EMCY 0x2310 (continuous over-current)" in by_name["emcy"].reason
    assert by_name["master_killed"].end_speed < by_name["master_killed"].peak_speed / 100
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary) == len(CASES) and all(row["passed"] for row in summary)
    assert "| emcy |" in (tmp_path / "report.md").read_text()


@pytest.mark.timeout(30)
def test_bus_off_and_a_refused_frame_stop_every_drive(rig, monkeypatch) -> None:
    """The interface's bus state (python-can's BusState; the virtual bus reports none of its
    own, so it is stood in for here) and a frame the bus refuses latch a bus fault: every
    enabled drive is told to quick-stop, no sample is handed on."""
    import time

    import can

    r = rig((1,), ("a",)).start()
    _enabled(r)
    bus_type = type(r.master.network.bus)
    monkeypatch.setattr(bus_type, "state", property(lambda self: can.BusState.ERROR), raising=False)
    r.master.last_sync = time.time()  # SYNC is not what stalls here
    r.master.watch(time.time())
    assert r.master.faults.bus == "bus-off (CAN controller)"
    assert r.master.drives[1].wanted == p.QUICK_STOP_ACTIVE
    r.step(2)
    assert r.bus[1].device.state in (p.QUICK_STOP_ACTIVE, p.SWITCH_ON_DISABLED)
    count = len(r.cycles)
    r.step(2)
    assert len(r.cycles) == count  # nothing handed on during a bus fault

    r2 = rig((2,), ("b",)).start()
    _enabled(r2)

    def refuse(msg, timeout=None):
        raise can.CanOperationError("Transmit buffer full")

    stamp = r2.step().stamp_ns
    monkeypatch.setattr(r2.master.network.bus, "send", refuse)
    r2.master.command({"b": 0.1}, stamp)
    assert r2.master.faults.bus == "bus: a frame could not be sent (Transmit buffer full)"


def test_ptos_run_plant_canopen_starts_the_master_in_place_of_the_simulator(tmp_path) -> None:
    from ptos_servo.cli import run
    from ptos_servo.cli.main import build_parser
    from ptos_servo.errors import UserError

    args = build_parser().parse_args(["run", "--plant", "canopen", "--setpoints", "1.0",
                                      "--record", str(tmp_path / "bag")])
    plan = dict(run.commands(args))
    assert "simulator" not in plan and plan["canopen"][0] == "canopen"
    assert any(w.startswith("can_channel:=ptos-run-") for w in plan["canopen"])
    assert any(w.endswith("canopen.yaml") for w in plan["controller"])  # input_delay T
    recorded = plan["recorder"]
    assert "drive_states" in recorded and "motor_state" not in recorded
    assert "drive_states=1" in plan["setpoint"]  # waits for the recorder on it
    lockstep = build_parser().parse_args(["run", "--plant", "canopen", "--mode", "lockstep"])
    with pytest.raises(UserError, match="realtime only"):
        run.commands(lockstep)


@pytest.mark.timeout(60)
def test_the_2pi_move_over_the_bus_settles_as_with_the_simulator(rig) -> None:
    """The controller core (its loop, as the node runs it) over the bus, lockstep: each
    SYNC's sample in, the answer out as RPDO acting at the next SYNC, with
    config/canopen.yaml's controller (the period modelled in tau_i). Its 2 pi move settles
    within 3 % of the same controller on the PMSM without the bus (offline), overshoot
    within 2 %."""
    import numpy as np

    from ptos_servo.closedloop.simulate import simulate
    from ptos_servo.core.metrics import move_metrics
    from ptos_servo.core.params import PtosParams
    from ptos_servo.drive.loop import ControlLoop
    from ptos_servo.supervision import SupervisionParams
    from ptos_servo.workspace import config_dir
    from ptos_sim.pmsm import PmsmPlant

    files = [config_dir() / "ptos_paper.yaml", config_dir() / "ptos_pmsm_drive.yaml"]
    target = 2 * math.pi
    plant = PmsmPlant()
    plant.reset()
    trace = simulate(PtosParams.from_files(files), plant, target, 0.4)
    reference = move_metrics(trace.t, trace.y_meas, target, y0=0.0)

    params = PtosParams.from_files([*files, config_dir() / "canopen.yaml"])
    assert params.tau_i == pytest.approx(0.0015 + T)
    r = rig((1,), ("rotor",)).start()
    _enabled(r)
    loop = ControlLoop(params, SupervisionParams(), 0.0)
    cycle = r.step()
    times, positions = [], []
    for k in range(200):
        t, y = k * T, cycle.samples["rotor"].position
        loop.receive(y, t, t)
        if k == 0:
            loop.setpoint(target, t)
        out = loop.cycle(t)
        r.master.command({"rotor": out.u_applied}, cycle.stamp_ns)
        times.append(t)
        positions.append(y)
        cycle = r.step()
    assert r.master.book.on_time == 200 and r.master.book.late == 0
    moved = move_metrics(np.array(times), np.array(positions), target, y0=0.0)
    assert moved.settling_time <= 1.03 * reference.settling_time
    assert moved.overshoot_percent <= 2.0
    print(f"over the bus {moved.settling_time:.4f} s, simulator {reference.settling_time:.4f} s, "
          f"overshoot {moved.overshoot_percent:.2f} %")
