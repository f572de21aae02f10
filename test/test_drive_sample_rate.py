"""The encoder's sample rate against T (pure drive loop, lockstep, deterministic).

An encoder sampled at 5 kHz or at 250 Hz while the controller is designed for T = 2 ms
(500 Hz) is a latched FAULT_SAMPLE_RATE (0 A until reset) with the measured rate in its log
line, once the window of ``sample_rate_window`` intervals is full (the first sample whose
window holds a majority of intervals off T: sample window + 1). A correct rate with seeded
jitter and dropped samples never trips it, over a move out and back and while holding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from log_lines import LogLines

from ptos_servo.core.params import PtosParams
from ptos_servo.drive.loop import ControlLoop, LoopOutput
from ptos_servo.drive.monitors import SampleRateMonitor
from ptos_servo.drive.state import MODE_FAULT, MODE_HOLD
from ptos_servo.errors import ParameterError
from ptos_servo.supervision import FAULT_NONE, FAULT_SAMPLE_RATE, SupervisionParams
from ptos_sim.double_integrator import DoubleIntegrator

T = 0.002  # s: the controller's period (the paper's)
WINDOW = SupervisionParams().sample_rate_window


class RateRig:
    """A loop and a double integrator, the encoder sampled at the given stamps [s]; the
    command of a sample is held until the next one."""

    def __init__(self, **supervision: float) -> None:
        self.plant = DoubleIntegrator(b=1120.0, counts_per_rev=10_000)
        self.log = LogLines()
        self.loop = ControlLoop(PtosParams(), SupervisionParams(**supervision), 0.0, self.log)
        self.t = 0.0
        self.outputs: list[LoopOutput] = []

    def sample_at(self, stamp: float) -> LoopOutput:
        u = self.outputs[-1].u_applied if self.outputs else 0.0
        if stamp > self.t:
            self.plant.advance(u, stamp - self.t)
        self.t = stamp
        out = self.loop.on_sample(self.plant.encoder_position(), stamp, stamp)
        self.outputs.append(out)
        return out

    def errors(self) -> list[str]:
        return [text for level, text in self.log.lines if level == "error"]


@pytest.mark.parametrize("rate", [5000.0, 250.0])
def test_an_encoder_at_another_rate_is_a_latched_fault_naming_the_rate(rate: float) -> None:
    rig = RateRig()
    interval = 1.0 / rate
    outs = [rig.sample_at(k * interval) for k in range(3 * WINDOW)]
    faulted = [k for k, o in enumerate(outs) if o.fault_bits & FAULT_SAMPLE_RATE]
    # sample 0 has no interval; sample WINDOW completes the window of WINDOW intervals
    assert faulted and faulted[0] == WINDOW, faulted[:3]
    assert all(o.mode == MODE_HOLD and o.fault_bits == FAULT_NONE for o in outs[:WINDOW])
    assert all(o.mode == MODE_FAULT and o.u_applied == 0.0 for o in outs[WINDOW:])  # latched
    line = next(e for e in rig.errors() if "sample rate" in e and "Hz" in e)
    assert f"encoder sample rate {rate:.4g} Hz" in line and "500 Hz" in line, line
    assert any("FAULT: encoder sample rate off 1/T" in e for e in rig.errors())
    # a reset is taken; the rate is still wrong: the fault is back a window later
    ok, reason = rig.loop.reset_fault(rig.t)
    assert ok, reason
    start = rig.t
    again = [rig.sample_at(start + (k + 1) * interval) for k in range(WINDOW + 2)]
    assert [k for k, o in enumerate(again) if o.fault_bits][0] == WINDOW - 1  # a fresh window


def test_a_correct_rate_with_jitter_and_dropped_samples_never_trips() -> None:
    rng = np.random.default_rng(20)
    rig = RateRig()
    n = 6000  # 12 s of samples
    # stamps k T + uniform jitter of +-0.4 T (intervals 0.2 T .. 1.8 T, a fifth of them
    # off the +-50 % band with the drops), 5 % of the samples dropped (intervals of 2 T, 3 T)
    stamps = np.arange(n) * T + rng.uniform(-0.4 * T, 0.4 * T, n)
    kept = stamps[rng.random(n) > 0.05]
    intervals = np.diff(kept)
    assert np.mean(np.abs(intervals - T) > 0.5 * T) > 0.15  # the jitter is not small
    targets = {500: 2 * math.pi, 2500: 0.0, 4500: -3.0}
    for k, stamp in enumerate(kept):
        if k in targets:
            rig.loop.setpoint(targets[k], stamp)
        out = rig.sample_at(float(stamp))
        assert out.fault_bits == FAULT_NONE, (k, out, rig.errors())
    assert abs(rig.plant.position + 3.0) < 0.01 and rig.outputs[-1].mode == MODE_HOLD
    assert not rig.errors()


def test_an_infinite_tolerance_disables_the_check() -> None:
    rig = RateRig(sample_rate_tolerance=math.inf)
    outs = [rig.sample_at(k * 0.0002) for k in range(3 * WINDOW)]
    assert all(o.fault_bits == FAULT_NONE for o in outs) and not rig.errors()


def test_the_monitor_is_the_median_of_its_window() -> None:
    monitor = SampleRateMonitor(T, 0.5, 5)
    # four intervals: the window is not full
    assert [monitor.off_rate(x) for x in (0.0002,) * 4] == [None] * 4
    assert monitor.off_rate(0.002) == pytest.approx(5000.0)  # 4 of 5 off: median 0.2 ms
    monitor.reset()
    # 2 of 5 off below the band and 1 above: the median is in the band
    for x in (0.0002, 0.0002, 0.0045, 0.0021, 0.0019):
        assert monitor.off_rate(x) is None
    assert monitor.median() == 0.0019
    assert monitor.off_rate(0.0002) is None  # 0.2 0.45 2.1 1.9 0.2 ms: 2 below
    assert monitor.off_rate(0.0002) is None  # 4.5 2.1 1.9 0.2 0.2 ms: 2 below
    assert monitor.off_rate(0.0002) == pytest.approx(5000.0)  # 2.1 1.9 0.2 0.2 0.2: median 0.2


@pytest.mark.parametrize("field, value", [("sample_rate_tolerance", 0.0),
                                          ("sample_rate_tolerance", -0.5),
                                          ("sample_rate_tolerance", math.nan),
                                          ("sample_rate_window", 2),
                                          ("sample_rate_window", 10.5)])
def test_the_parameters_are_validated(field: str, value: float) -> None:
    with pytest.raises(ParameterError, match=field):
        SupervisionParams(**{field: value})
