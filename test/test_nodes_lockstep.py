"""Lockstep closed loop over DDS (controller, simulator and probe nodes in process,
:mod:`loop_harness`).

The lockstep loop takes the same samples as the offline core loop (u_k from y_k held over
[t_k, t_k + T)), so from the first set-point on it must reproduce
:func:`ptos_servo.closedloop.simulate.simulate` on the same plant, set-point for set-point:
settling times of the pi, 2 pi and 4 pi moves within +-2 ms (issue 5), and, stronger, the
same encoder readings and commands to 1e-9 (so every run is the offline one: that two
recorded runs are identical on every topic is ``test_cli_run``'s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros_probe import PMSM_CONFIG, PTOS_CONFIG

from ptos_servo.core.modes import Mode

pytestmark = pytest.mark.ros

PLANT = "pmsm"
#: absolute targets: moves of pi, 2 pi and 4 pi, each from rest
TARGETS = (math.pi, 3 * math.pi, 7 * math.pi)
HOLD = 0.3  # s of simulated time per move


def lockstep_run(loop) -> dict[str, np.ndarray]:
    """One run: the three moves; controller_state from the first set-point on."""
    probe = loop.probe
    loop.controller("use_sim_time:=true")
    loop.simulator("mode:=lockstep", f"plant:={PLANT}")
    probe.spin_until(lambda: len(probe.states) > 0, 30.0, "the loop to start")
    first = None
    for target in TARGETS:
        probe.publish_setpoint(target)
        probe.spin_until(lambda: probe.states[-1][1].setpoint == target, 10.0,
                         f"set-point {target} in controller_state")
        start = len(probe.states) - 1
        while start > 0 and probe.states[start - 1][1].setpoint == target:
            start -= 1
        first = start if first is None else first
        t0 = probe.state_arrays(start)["t"][0]
        probe.spin_until(lambda: probe.state_arrays(len(probe.states) - 1)["t"][0] >= t0 + HOLD,
                         10.0, f"{HOLD} s of simulated time after set-point {target}")
    return probe.state_arrays(first)


def offline(run: dict[str, np.ndarray]):
    """The offline loop with the run's set-point changes at the same instants."""
    from ptos_servo.core.params import PtosParams
    from ptos_servo.closedloop.simulate import simulate
    from ptos_sim.params import PmsmConfig
    from ptos_sim.stepping import SimulatorSettings, make_plant

    params = PtosParams.from_yaml(PTOS_CONFIG)
    plant, _ = make_plant(SimulatorSettings(plant=PLANT), PmsmConfig.from_yaml(PMSM_CONFIG))
    plant.reset()
    t = run["t"] - run["t"][0]
    changes = [(t[k], run["r"][k]) for k in np.flatnonzero(np.diff(run["r"], prepend=np.nan))]

    def setpoint(time: float) -> float:
        return [r for tc, r in changes if tc <= time + 1e-9][-1]

    return simulate(params, plant, setpoint, duration=len(t) * params.T), changes


def settling_times(t: np.ndarray, y: np.ndarray, changes) -> list[float]:
    from ptos_servo.core.metrics import move_metrics

    out, y0 = [], 0.0
    for i, (tc, r) in enumerate(changes):
        end = changes[i + 1][0] if i + 1 < len(changes) else np.inf
        keep = t < end - 1e-9
        out.append(move_metrics(t[keep], y[keep], r, start=tc, y0=y0).settling_time)
        y0 = r
    return out


def test_lockstep_reproduces_offline(loop) -> None:
    run = lockstep_run(loop)

    dt = np.diff(run["t"])
    assert np.allclose(dt, 0.002, atol=1e-9), "a controller_state sample was lost or repeated"
    assert set(run["mode"]) <= {Mode.PTOS, Mode.SPEED_REGULATION, Mode.HOLD}, "no fault or idle sample once moving"
    # on simulated time the command acts at its sample (the plant waits for it)
    assert (run["latency"] == 0.0).all()

    trace, changes = offline(run)
    assert [r for _, r in changes] == list(TARGETS)
    t = run["t"] - run["t"][0]
    dds = settling_times(t, run["y"], changes)
    ref = settling_times(trace.t, trace.y_meas, changes)
    assert all(math.isfinite(s) for s in dds), dds
    assert np.allclose(dds, ref, atol=0.002), (dds, ref)
    # the paper's Fig. 9 (0.106, 0.128, 0.172 s) is the neighbourhood we expect
    assert np.allclose(dds, (0.106, 0.128, 0.172), atol=0.02), dds
    n = min(len(t), len(trace.t))
    assert np.max(np.abs(run["y"][:n] - trace.y_meas[:n])) < 1e-9
    assert np.max(np.abs(run["u"][:n] - trace.u[:n])) < 1e-9


@pytest.mark.parametrize("hold_on_start", [True, False])
def test_loaded_axis_before_the_first_setpoint(loop, hold_on_start) -> None:
    """With T_L = 0.24 N m and no set-point yet: hold_on_start holds the start position
    (HOLD: the load step sags it by < 0.2 rad until d_hat has caught up, then back within
    2 counts); without it the controller commands 0 A and the load
    turns the axis away (IDLE)."""
    probe = loop.probe
    loop.controller("use_sim_time:=true", f"hold_on_start:={str(hold_on_start).lower()}")
    loop.simulator("mode:=lockstep", "plant:=pmsm", "load_torque:=0.24")
    probe.spin_until(lambda: len(probe.states) > 0 and probe.state_arrays(
        len(probe.states) - 1)["t"][0] >= 0.3, 30.0, "0.3 s of simulated time")
    run = probe.state_arrays()
    count = 2 * math.pi / 10_000
    late = run["t"] >= 0.2
    start = 0.0  # the simulated motor starts at rest at 0 rad (the probe may join later)
    if hold_on_start:
        assert set(run["mode"][late]) <= {3}  # MODE_HOLD
        assert np.all(run["r"] == start)
        assert np.max(np.abs(run["y"] - start)) < 0.2
        assert np.max(np.abs(run["y"][late] - start)) <= 2 * count
    else:
        assert set(run["mode"]) == {Mode.IDLE} and np.all(run["u"] == 0.0)  # 0 A
        assert run["y"][-1] < -1.0  # 0.24 N m on 6.4e-4 kg m^2: ~ -24 rad in 0.3 s
