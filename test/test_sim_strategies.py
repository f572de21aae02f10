"""The simulator's realtime and lockstep strategies without DDS: a fake clock (explicit
times), the exact double integrator (1) for closed forms, the PMSM for determinism."""

from __future__ import annotations

import math

import pytest

from ptos_sim.lockstep import SETPOINT_TIMEOUT_FACTOR, LockstepStrategy
from ptos_sim.params import PmsmConfig
from ptos_sim.realtime import RealtimeStrategy
from ptos_sim.sampling import StepOutput
from ptos_sim.stepping import (FAULT_COMMAND_TIMEOUT, FAULT_LOCKSTEP_TIMEOUT, FAULT_MULTIPLE_MASTERS,
                               SimulatorSettings,
                               make_plant)

B = 1120.0  # b of the paper's plant [rad/(s^2 A)]
T = 0.002
MS = 1_000_000  # ns


def plant_for(settings: SimulatorSettings, load_torque: float = 0.0):
    plant, load = make_plant(settings, PmsmConfig(load_torque=load_torque))
    plant.reset()
    return plant, load


def texts(out: StepOutput) -> list[str]:
    return [n.text for n in out.notes]


# --- real time ------------------------------------------------------------------------------

def realtime(load_torque: float = 0.0, **changes) -> RealtimeStrategy:
    settings = SimulatorSettings(plant="double_integrator", **changes)
    return RealtimeStrategy(plant_for(settings, load_torque)[0], settings, now_ns=0)


def test_realtime_holding_brake_until_the_first_valid_command() -> None:
    sim = realtime(load_torque=0.24, motor_state_rate=500.0)
    for k in range(150):  # 0.3 s with T_L = 0.24 N m and nobody commanding
        out = sim.tick(k * 2 * MS)
        assert out.faults == 0 and out.notes == [] and out.sample is not None
        assert out.sample.position == 0.0 and out.sample.stamp_ns == k * 2 * MS
        assert out.sample.motor_state is not None and out.sample.motor_state["speed"] == 0.0
    assert sim.plant.time == 0.0
    refused = sim.command(math.nan, 300 * MS)  # a NaN does not release the brake
    assert not sim.released and "not finite" in texts(refused)[0]
    first = sim.command(0.5, 301 * MS)
    assert sim.released and texts(first) == ["first i_q command: holding brake released"]
    sim.tick(303 * MS)  # from the release on the load acts: d = -T_L / k_t
    assert sim.plant.speed == pytest.approx(B * (0.5 - 0.24 / 0.712) * 0.002, rel=1e-12)


def test_realtime_command_takes_effect_at_its_arrival() -> None:
    """v(t) = b (1.0 * 3 ms + 0.5 * 1 ms) for i_q* = 1 A from 0 and 0.5 A from 3 ms."""
    sim = realtime()
    sim.tick(0)
    sim.command(1.0, 0)
    assert sim.tick(2 * MS).sample.stamp_ns == 2 * MS
    assert sim.plant.speed == pytest.approx(B * 1.0 * 0.002, rel=1e-12)
    sim.command(0.5, 3 * MS)
    sim.tick(4 * MS)
    assert sim.plant.speed == pytest.approx(B * (0.003 + 0.5 * 0.001), rel=1e-12)
    assert sim.plant.position == pytest.approx(
        B * (0.5 * 0.003**2 + 0.003 * 0.001 + 0.5 * 0.5 * 0.001**2), rel=1e-12)


def test_realtime_watchdog_zeroes_the_current_and_reports_once_per_edge() -> None:
    sim = realtime(command_timeout=0.02)
    sim.command(1.0, 0)
    assert (sim.tick(19 * MS).faults, sim.iq_ref) == (0, 1.0)
    out = sim.tick(21 * MS)
    assert (out.faults, sim.iq_ref) == (FAULT_COMMAND_TIMEOUT, 0.0)
    v = sim.plant.speed
    sim.tick(23 * MS)
    assert sim.plant.speed == v  # 0 A from the tick that found the command stale
    sim.command(-1.0, 24 * MS)
    assert sim.tick(25 * MS).faults == 0
    sim.update(SimulatorSettings(plant="double_integrator", command_timeout=1.0))
    assert sim.tick(524 * MS).faults == 0  # the longer timeout applies at once


def test_realtime_clamps_to_current_limit_and_ignores_nan() -> None:
    sim = realtime(current_limit=2.7, command_timeout=0.02, motor_state_rate=500.0)
    out = sim.command(1e9, 0)
    assert sim.iq_ref == 2.7 and any("clamped to +2.7 A" in t for t in texts(out))
    assert [texts(sim.command(1e9, k * MS // 10)) for k in range(1, 10)] == [[]] * 9  # one line per burst
    state = sim.tick(2 * MS).sample.motor_state
    assert sim.plant.speed == pytest.approx(B * 2.7 * 0.002, rel=1e-12)
    assert (state["iq"], state["iq_ref"], state["commands_clamped"]) == (2.7, 2.7, 10)
    # NaN, inf: ignored, the last valid reference stays; the watchdog counts from it
    sim.command(-1.0, 10 * MS)
    for k, bad in enumerate((math.nan, math.inf, -math.inf, math.nan)):
        sim.command(bad, (11 + k) * MS)
        assert sim.iq_ref == -1.0
    state = sim.tick(12 * MS).sample.motor_state
    assert (state["iq_ref"], state["commands_rejected"]) == (-1.0, 4)
    sim.command(math.nan, 29 * MS)
    out = sim.tick(31 * MS)  # 21 ms after the last valid command, NaN or not
    assert (out.faults, sim.iq_ref) == (FAULT_COMMAND_TIMEOUT, 0.0)
    assert all(math.isfinite(v) for v in out.sample.motor_state.values())


def test_realtime_motor_state_every_n_samples() -> None:
    sim = realtime(motor_state_rate=100.0)  # every 5th sample at 500 Hz
    due = [sim.tick(k * 2 * MS).sample.motor_state is not None for k in range(11)]
    assert due == [k % 5 == 0 for k in range(11)]
    assert sim.samples == 11


# --- lockstep -------------------------------------------------------------------------------

def lockstep(plant: str = "double_integrator", **changes) -> LockstepStrategy:
    settings = SimulatorSettings(plant=plant, mode="lockstep", lockstep_timeout=0.5, **changes)
    return LockstepStrategy(plant_for(settings)[0], settings)


def started(sim: LockstepStrategy) -> StepOutput:
    """Discovery incomplete at wall 0.1 s, complete at 0.2 s: the start; return its output."""
    assert sim.watch(0.1, lambda: False) == StepOutput()
    out = sim.watch(0.2, lambda: True)
    assert sim.running
    return out


def test_lockstep_starts_once_discovery_is_complete() -> None:
    sim = lockstep()
    assert sim.watch(0.0, lambda: False) == StepOutput()
    assert sim.watch(0.1, lambda: False) == StepOutput() and not sim.running
    out = sim.watch(0.13, lambda: True)  # at once: no fixed wait after discovery
    assert texts(out) == ["lockstep: controller found, starting at t = 0"]
    assert (out.clock_ns, out.sample.stamp_ns, out.faults) == (0, 0, None)
    sim.watch(0.51, lambda: 1 / 0)  # running: the graph is not asked again


def test_lockstep_steps_once_per_answer_with_that_command() -> None:
    sim = lockstep()
    started(sim)
    assert sim.command(1.0, 2 * MS, wall=0.21) == StepOutput()  # answers no published sample
    out = sim.command(1.0, 0, wall=0.21)
    assert (out.faults, out.clock_ns, out.sample.stamp_ns) == (0, 2 * MS, 2 * MS)
    assert sim.plant.speed == pytest.approx(B * 1.0 * T, rel=1e-12)
    assert sim.command(1.0, 0, wall=0.22) == StepOutput()  # a repeated answer steps nothing
    sim.command(-0.5, 2 * MS, wall=0.22)
    assert sim.plant.speed == pytest.approx(B * 0.5 * T, rel=1e-12)
    assert sim.plant.time == pytest.approx(2 * T) and sim.samples == 3


def test_lockstep_timeout_steps_with_0_A_and_reports_the_fault() -> None:
    sim = lockstep()
    started(sim)
    sim.command(1.0, 0, wall=0.21)  # sample 1 sent at wall 0.21 s
    v = sim.plant.speed
    assert sim.watch(0.70, lambda: True) == StepOutput()
    out = sim.watch(0.72, lambda: True)
    assert (out.faults, out.sample.stamp_ns, sim.iq_ref) == (FAULT_LOCKSTEP_TIMEOUT, 4 * MS, 0.0)
    assert sim.plant.speed == v
    assert sim.command(1.0, 2 * MS, wall=0.73) == StepOutput()  # too late for sample 1
    assert sim.command(1.0, 4 * MS, wall=0.73).faults == 0  # the fault clears


def test_lockstep_clamps_and_holds_the_last_valid_command_over_nan() -> None:
    """command_timeout counts simulated time in lockstep: 10 samples of NaN at T = 2 ms
    keep the last valid reference for 20 ms, then 0 A."""
    sim = lockstep(current_limit=2.7, command_timeout=0.02)
    started(sim)
    out = sim.command(1e9, 0, wall=0.21)
    assert sim.iq_ref == 2.7 and "clamped to +2.7 A" in texts(out)[0]
    assert sim.plant.speed == pytest.approx(B * 2.7 * T, rel=1e-12)
    applied = []
    for k in range(1, 13):
        sim.command(math.nan, k * 2 * MS, wall=0.21 + 1e-4 * k)
        applied.append(sim.iq_ref)
    assert applied == [2.7] * 10 + [0.0] * 2  # t_k - 0 <= 20 ms, then stale
    assert (sim.limit.clamped, sim.limit.rejected) == (1, 12)
    assert sim.samples == 14  # every NaN still answered its sample


def test_lockstep_setpoint_barriers_and_stop_time() -> None:
    """Set-points due every 10 ms (every 5th sample); the run ends at 20 ms."""
    sim = lockstep(setpoint_period=0.01, stop_time=0.02)
    out = started(sim)
    assert (out.clock_ns, out.sample) == (0, None)  # sample 0 waits for set-point 0
    out = sim.setpoint(0.25)
    assert out.sample.stamp_ns == 0
    wall = 0.25
    for k in range(4):
        out = sim.command(0.1, k * 2 * MS, wall)
        assert out.sample.stamp_ns == (k + 1) * 2 * MS
    out = sim.command(0.1, 8 * MS, wall)
    assert (out.clock_ns, out.sample) == (10 * MS, None)  # waits for set-point 1
    assert sim.setpoint(0.26).sample.stamp_ns == 10 * MS
    for k in range(5, 9):
        sim.command(0.1, k * 2 * MS, wall)
    out = sim.command(0.1, 18 * MS, 0.3)
    assert out.sample is None  # set-point 2 due at 20 ms... and the run ends there
    assert texts(out) == ["lockstep: stop_time reached at t = 0.020000 s"] and sim.ended
    assert out.clock_ns == 20 * MS
    assert sim.watch(5.0, lambda: True) == StepOutput()  # ended: nothing more, no fault


def test_lockstep_missing_setpoint_is_waited_for_lockstep_timeout() -> None:
    sim = lockstep(setpoint_period=0.01)
    started(sim)
    # held from 0.2 s; a set-point is waited for SETPOINT_TIMEOUT_FACTOR x lockstep_timeout
    assert sim.watch(0.2 + SETPOINT_TIMEOUT_FACTOR * 0.5 - 0.01, lambda: True) == StepOutput()
    out = sim.watch(0.2 + SETPOINT_TIMEOUT_FACTOR * 0.5 + 0.01, lambda: True)
    assert out.sample.stamp_ns == 0 and "did not arrive" in texts(out)[0]
    assert sim.setpoint(6.0) == StepOutput()  # the late one counts, releases nothing


def test_lockstep_is_deterministic_on_the_pmsm() -> None:
    """The same answers give the same samples, bit for bit, whatever the wall times."""
    runs = []
    for wall_step in (1e-4, 3e-3):
        sim = lockstep(plant="pmsm", motor_state_rate=500.0)
        samples = [started(sim).sample]
        for k in range(100):
            iq = 1e9 if k < 40 else (math.nan if k % 7 == 0 else -1.0)
            samples.append(sim.command(iq, k * 2 * MS, 0.2 + wall_step * k).sample)
        runs.append(samples)
    assert runs[0] == runs[1]
    assert max(abs(s.motor_state["iq"]) for s in runs[0]) <= 2.7 * 1.10


# --- one master per axis ----------------------------------------------------------------------

def test_a_second_commander_latches_0_A_in_real_time() -> None:
    """Two publishers on iq_command: FAULT_MULTIPLE_MASTERS latched, every command taken as
    0 A from then on (the rotor coasts: v stays what it was on the double integrator), the
    bit on every tick's faults and on motor_state; one publisher again keeps it."""
    sim = realtime(motor_state_rate=500.0)
    sim.tick(0)
    assert sim.command_sources(1) == StepOutput()
    sim.command(1.0, 0)
    out = sim.tick(10 * MS)
    assert out.faults == 0 and out.sample.motor_state["fault_bits"] == 0
    v = sim.plant.speed
    assert v == pytest.approx(B * 1.0 * 0.010, rel=1e-12)
    raised = sim.command_sources(2)
    assert raised.faults == FAULT_MULTIPLE_MASTERS and "2 publishers on iq_command" in texts(raised)[0]
    assert sim.iq_ref == 0.0
    for k in range(6, 50):
        sim.command((-1.0) ** k, k * 2 * MS + MS)  # the two masters' commands: taken as 0 A
        out = sim.tick((k + 1) * 2 * MS)
        assert out.faults == FAULT_MULTIPLE_MASTERS and sim.iq_ref == 0.0
        assert out.sample.motor_state["fault_bits"] == FAULT_MULTIPLE_MASTERS
    assert sim.plant.speed == pytest.approx(v, rel=1e-12)  # no current acted
    assert sim.command_sources(1) == StepOutput()  # latched: one master again changes nothing
    sim.command(1.0, 101 * MS)
    assert sim.tick(102 * MS).faults == FAULT_MULTIPLE_MASTERS and sim.iq_ref == 0.0


def test_a_second_commander_latches_0_A_in_lockstep() -> None:
    sim = lockstep()
    started(sim)
    sim.command(1.0, 0, wall=0.21)
    v = sim.plant.speed
    assert sim.command_sources(2).faults == FAULT_MULTIPLE_MASTERS
    out = sim.command(1.0, 2 * MS, wall=0.22)  # answered, stepped, with 0 A
    assert (out.faults, sim.iq_ref, out.sample.stamp_ns) == (FAULT_MULTIPLE_MASTERS, 0.0, 4 * MS)
    assert sim.plant.speed == v
    sim.command(math.nan, 4 * MS, wall=0.23)  # a refused command: still 0 A, not the last one
    assert sim.iq_ref == 0.0 and sim.plant.speed == v
    assert sim.watch(0.80, lambda: True).faults == FAULT_LOCKSTEP_TIMEOUT | FAULT_MULTIPLE_MASTERS
