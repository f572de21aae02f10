"""Simulator stepping logic: held command with timeout, lockstep pairing, plants (no rclpy)."""

from __future__ import annotations

import math

import pytest

from ptos_servo.errors import ParameterError
from ptos_sim.params import PmsmConfig
from ptos_sim.stepping import CommandHold, LockstepGate, RuntimeLoad, SimulatorSettings, make_plant


def test_settings_defaults_and_validation() -> None:
    s = SimulatorSettings()
    assert (s.plant, s.mode, s.period) == ("pmsm", "realtime", 0.002)
    assert s.motor_state_every == 5  # 100 Hz at 500 Hz
    assert SimulatorSettings(motor_state_rate=500.0).motor_state_every == 1
    for change, name in [({"plant": "dc"}, "plant"), ({"mode": "fast"}, "mode"),
                         ({"motor_state_rate": 501.0}, "motor_state_rate"),
                         ({"command_timeout": 0.0}, "command_timeout"),
                         ({"period": math.nan}, "period")]:
        with pytest.raises(ParameterError, match=name):
            SimulatorSettings(**change)


def test_command_held_then_zero_after_timeout() -> None:
    hold = CommandHold(timeout=0.02)
    assert hold.stale(0.0) and hold.current(0.0) == 0.0
    assert hold.receive(1.2, 1.0)
    assert hold.current(1.019) == 1.2
    assert hold.current(1.021) == 0.0
    assert not hold.receive(math.nan, 1.03)
    assert hold.current(1.03) == 0.0


def test_lockstep_gate_pairs_by_stamp_once() -> None:
    gate = LockstepGate(timeout=0.5)
    assert not gate.answers(0)  # nothing awaited
    gate.sent(2_000_000, wall_now=10.0)
    assert not gate.answers(0)  # answers an older sample
    assert gate.answers(2_000_000)
    assert not gate.answers(2_000_000)  # a duplicate does not step twice
    assert gate.awaiting is None


def test_lockstep_gate_expires_once_after_the_timeout() -> None:
    gate = LockstepGate(timeout=0.5)
    gate.sent(4_000_000, wall_now=10.0)
    assert not gate.expired(10.49)
    assert gate.expired(10.51)
    assert not gate.expired(11.0)
    assert not gate.answers(4_000_000)  # too late: the simulator has moved on


def test_runtime_load_drives_the_double_integrator() -> None:
    plant, load = make_plant(SimulatorSettings(plant="double_integrator"),
                             PmsmConfig(load_torque=0.0))
    plant.reset()
    plant.advance(0.0, 0.01)
    assert plant.speed == 0.0
    load.set(0.1)  # d = -T_L / k_t, v' = b d
    plant.advance(0.0, 0.01)
    assert plant.speed == pytest.approx(1120.0 * (-0.1 / 0.712) * 0.01, rel=1e-12)
    with pytest.raises(ParameterError, match="load_torque"):
        load.set(math.inf)


def test_runtime_load_is_a_load_function() -> None:
    load = RuntimeLoad(0.24)
    assert load(0.0, 10.0) == 0.24


def test_lockstep_schedule_barriers_and_end() -> None:
    """Set-point i is due at the first sample whose instant k T reaches i P; the run ends at
    the first sample at or past stop_time."""
    import math

    from ptos_sim.stepping import LockstepSchedule, SimulatorSettings

    schedule = LockstepSchedule(SimulatorSettings(mode="lockstep", period=0.002,
                                                  setpoint_period=0.3703, stop_time=0.7406))
    due = [schedule.setpoints_due(k) for k in range(0, 372)]
    assert due[0] == 1 and due[185] == 1 and due[186] == 2  # 0.370 < 0.3703 <= 0.372
    assert due[370] == 2 and due[371] == 3
    assert not schedule.ends(370) and schedule.ends(371)  # 0.742 >= 0.7406
    free = LockstepSchedule(SimulatorSettings(mode="lockstep"))
    assert free.setpoints_due(10**6) == 0 and not free.ends(10**9)
    with pytest.raises(ParameterError, match="stop_time"):
        SimulatorSettings(stop_time=math.nan)
    with pytest.raises(ParameterError, match="lockstep_subscribers"):
        SimulatorSettings(lockstep_subscribers=0)
