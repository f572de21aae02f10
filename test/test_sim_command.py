"""The drive's reference stage: current limit, refusal of non-finite commands, one log line
per burst (pure, no rclpy), and the PMSM current loop's transient under clamped references."""

from __future__ import annotations

import math
import random

import pytest

from ptos_servo.errors import ParameterError
from ptos_servo.validation import field_specs
from ptos_sim.command import BURST_QUIET, BURST_REPEAT, BurstLog, CurrentLimit
from ptos_sim.params import PmsmConfig
from ptos_sim.pmsm import PmsmPlant
from ptos_sim.stepping import SimulatorSettings

LIMIT = SimulatorSettings().current_limit
#: The PMSM's |i_q| may exceed the clamped reference by the Table 1 current loop's overshoot
#: (its derivative gain kicks at each reversal of i_q*): single steps and reversals stay
#: below the limit (<= 2.46 A), the worst sequence found, bang-bang of +-I_max at 1 kHz at
#: about 450 rad/s, peaks at 2.865 A (+6.1 %); the bound keeps a margin over that.
PMSM_OVERSHOOT = 0.10


def test_default_limit_is_the_assumed_peak_of_the_paper_motor() -> None:
    assert LIMIT == pytest.approx(3 * 0.9)  # ASSUMED: 3 x rated 0.9 A of the 60CB020C
    spec = field_specs(SimulatorSettings)["current_limit"]
    assert (spec.unit, spec.low, spec.low_open, spec.high, spec.read_only) == ("A", 0.0, True, 100.0, True)
    with pytest.raises(ParameterError, match="current_limit"):
        SimulatorSettings(current_limit=0.0)
    with pytest.raises(ParameterError, match="current_limit"):
        SimulatorSettings(current_limit=math.inf)


def test_finite_commands_are_clamped_to_the_limit() -> None:
    stage = CurrentLimit(2.7)
    assert stage.take(1.5, 0.0).iq == 1.5 and stage.take(-2.7, 0.0).iq == -2.7
    assert stage.clamped == 0
    assert stage.take(1e9, 0.0).iq == 2.7
    assert stage.take(-1e300, 0.0).iq == -2.7
    assert stage.take(2.7000001, 0.0).iq == 2.7
    assert (stage.clamped, stage.rejected) == (3, 0)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_commands_are_refused(bad: float) -> None:
    stage = CurrentLimit(2.7)
    intake = stage.take(bad, 0.0)
    assert intake.iq is None and "not finite" in (intake.note or "")
    assert (stage.clamped, stage.rejected) == (0, 1)


def test_one_line_per_burst_with_the_count_of_the_silent_ones() -> None:
    stage = CurrentLimit(2.7)
    notes = [stage.take(1e9, 0.001 * i).note for i in range(100)]  # 100 commands in 0.1 s
    assert notes[0] is not None and "clamped to +2.7 A" in notes[0]
    assert notes[1:] == [None] * 99
    later = stage.take(-1e9, 0.099 + BURST_QUIET).note  # a new burst after a quiet second
    assert later is not None and "clamped to -2.7 A" in later and "99 more" in later
    # refusals are counted and paced separately
    assert stage.take(math.nan, 0.2).note is not None
    assert stage.take(math.nan, 0.21).note is None
    assert (stage.clamped, stage.rejected) == (101, 2)


def test_a_long_burst_repeats_its_line_at_most_every_repeat_seconds() -> None:
    log = BurstLog(quiet=1.0, repeat=10.0)
    lines = [t for t in (0.002 * k for k in range(12_500)) if log.event(t) is not None]  # 25 s
    assert lines == pytest.approx([0.0, 10.0, 20.0])
    assert log.event(25.0 + 1.0) == 2_499  # new burst: the ones since the line at 20 s
    assert (BURST_QUIET, BURST_REPEAT) == (1.0, 10.0)


def _peak_current(references: list[tuple[float, float]]) -> float:
    """Largest |i_q| [A] of the paper's PMSM (Table 1 current loop) driven from rest by the
    clamped references, each (i_q* [A], duration [s]), sampled every current-loop tick."""
    plant = PmsmPlant(PmsmConfig())
    plant.reset()
    stage = CurrentLimit(LIMIT)
    h = plant.config.current_loop.period
    peak = 0.0
    for wanted, duration in references:
        iq_ref = stage.take(wanted, 0.0).iq
        assert iq_ref is not None
        for _ in range(round(duration / h)):
            plant.advance(iq_ref, h)
            peak = max(peak, abs(plant.state()["iq"]))
    return peak


def test_pmsm_current_stays_within_the_limit_plus_the_loop_overshoot() -> None:
    """The transient tolerance of the DDS test: 1e9 A commands, reversals at speed (also in
    voltage saturation, about 378 rad/s) and bang-bang at 500 Hz and 1 kHz keep
    |i_q| <= 1.1 I_max;
    unclamped, 1e9 A drives over 10 A within 10 ms."""
    rng = random.Random(1)
    cases = {
        "step, then reversal at speed": [(1e9, 0.05), (-1e9, 0.05)],
        "reversal in voltage saturation": [(1e9, 0.2), (-1e9, 0.05)],
        "bang-bang at 500 Hz at speed": [(1e9, 0.2)] + [((-1) ** k * 1e9, 0.002) for k in range(100)],
        "bang-bang at 1 kHz at speed (the worst found)":
            [(1e9, 0.15)] + [((-1) ** k * 1e9, 0.0012) for k in range(25)],
        "random signs": [(rng.choice((-1e9, 1e9)), 0.002) for _ in range(200)],
    }
    for name, references in cases.items():
        peak = _peak_current(references)
        assert peak <= LIMIT * (1 + PMSM_OVERSHOOT), (name, peak)
        assert peak >= 0.85 * LIMIT, (name, peak)  # the limit is actually reached
    unlimited = PmsmPlant(PmsmConfig())
    unlimited.reset()
    unlimited.advance(1e9, 0.01)
    assert abs(unlimited.state()["iq"]) > 4 * LIMIT
