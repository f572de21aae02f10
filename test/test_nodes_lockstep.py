"""Lockstep closed loop over DDS (controller and simulator as separate processes).

The lockstep loop takes the same samples as the offline core loop (u_k from y_k held over
[t_k, t_k + T)), so from the first set-point on it must reproduce
:func:`ptos_servo.closedloop.simulate.simulate` on the same plant, set-point for set-point:
settling times of the pi, 2 pi and 4 pi moves within +-2 ms (issue 5), and, stronger, the
same encoder readings and commands to 1e-9. Two runs are identical
(the move from rest bit for bit; the later ones given their set-point instants).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros_probe import PMSM_CONFIG, PTOS_CONFIG, Probe, ptos_node_argv

from ptos_servo.core.modes import Mode

pytestmark = pytest.mark.ros

PLANT = "pmsm"
#: absolute targets: moves of pi, 2 pi and 4 pi, each from rest
TARGETS = (math.pi, 3 * math.pi, 7 * math.pi)
HOLD = 0.3  # s of simulated time per move


def lockstep_run(processes, ros_context) -> dict[str, np.ndarray]:
    """One run: the three moves; controller_state from the first set-point on."""
    probe = Probe(ros_context)
    try:
        processes.start("controller", ptos_node_argv("controller", "use_sim_time:=true"))
        processes.start("simulator", ptos_node_argv(
            "simulator", "mode:=lockstep", f"plant:={PLANT}"))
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
    finally:
        probe.close()
        processes.stop_all(timeout=3.0)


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


def test_lockstep_reproduces_offline_and_is_deterministic(processes, ros_context) -> None:
    first = lockstep_run(processes, ros_context)
    second = lockstep_run(processes, ros_context)

    dt = np.diff(first["t"])
    assert np.allclose(dt, 0.002, atol=1e-9), "a controller_state sample was lost or repeated"
    assert set(first["mode"]) <= {Mode.PTOS, Mode.SPEED_REGULATION, Mode.HOLD}, "no fault or idle sample once moving"
    # on simulated time the command acts at its sample (the plant waits for it)
    assert (first["latency"] == 0.0).all() and (second["latency"] == 0.0).all()

    for run in (first, second):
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

    # deterministic: the move from rest is bit for bit the same in both runs. (The later
    # set-points come from a free-running publisher and land on a sample that depends on
    # the scheduler; given those instants both runs equal the offline loop, checked above.)
    a, b = moves(first)[0], moves(second)[0]
    for key in ("r", "y", "u", "mode"):
        assert np.array_equal(a[key], b[key]), key


def moves(run: dict[str, np.ndarray]) -> list[dict[str, np.ndarray]]:
    """The first HOLD seconds after each set-point change."""
    n = round(HOLD / 0.002)
    starts = np.flatnonzero(np.diff(run["r"], prepend=np.nan))
    return [{k: v[i:i + n] for k, v in run.items() if k != "t"} for i in starts]


@pytest.mark.parametrize("hold_on_start", [True, False])
def test_loaded_axis_before_the_first_setpoint(processes, ros_context, hold_on_start) -> None:
    """With T_L = 0.24 N m and no set-point yet: hold_on_start holds the start position
    (HOLD: the load step sags it by < 0.2 rad until d_hat has caught up, then back within
    2 counts); without it the controller commands 0 A and the load
    turns the axis away (IDLE)."""
    probe = Probe(ros_context)
    try:
        processes.start("controller", ptos_node_argv(
            "controller", "use_sim_time:=true", f"hold_on_start:={str(hold_on_start).lower()}"))
        processes.start("simulator", ptos_node_argv(
            "simulator", "mode:=lockstep", "plant:=pmsm", "load_torque:=0.24"))
        probe.spin_until(lambda: len(probe.states) > 0 and probe.state_arrays(
            len(probe.states) - 1)["t"][0] >= 0.3, 30.0, "0.3 s of simulated time")
        run = probe.state_arrays()
    finally:
        probe.close()
        processes.stop_all(timeout=3.0)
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
