"""Set-point schedules (:mod:`ptos_servo.setpoints`): closed forms and edge cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ptos_servo.errors import ParameterError
from ptos_servo.setpoints import Schedule, sequence, square


def test_sequence_holds_each_target_in_turn() -> None:
    targets = [0.0, math.pi, -2.5, 1e3]
    schedule = sequence(targets, 0.25)
    assert isinstance(schedule, Schedule)
    assert schedule.events == [(0.25 * i, r) for i, r in enumerate(targets)]
    assert schedule.end == 0.25 * len(targets)  # the last target is held for one hold too


def test_sequence_of_one_target_and_of_integers() -> None:
    # one target: published at 0, held `hold`; numpy and int values come out as floats
    assert sequence([np.float64(3.0)], 2) == ([(0.0, 3.0)], 2.0)
    (_, r), = sequence([7], 1.0).events
    assert type(r) is float


def test_square_wave_closed_form() -> None:
    amplitude, period, cycles, offset = 6.283, 1.0, 3, -1.0
    events, end = square(amplitude, period, cycles, offset)
    assert [t for t, _ in events] == [k * period / 2 for k in range(2 * cycles)]
    assert [r for _, r in events] == [offset + amplitude, offset] * cycles
    assert end == cycles * period
    assert square(1.0, 0.4, 1) == ([(0.0, 1.0), (0.2, 0.0)], 0.4)  # offset 0 by default


@pytest.mark.parametrize("make, name", [
    (lambda: sequence([], 1.0), "target"),
    (lambda: sequence([1.0, math.nan], 1.0), "target"),
    (lambda: sequence([math.inf], 1.0), "target"),
    (lambda: sequence([1.0], 0.0), "hold"),
    (lambda: sequence([1.0], -0.5), "hold"),
    (lambda: sequence([1.0], math.inf), "hold"),
    (lambda: sequence([True], 1.0), "target"),
    (lambda: square(1.0, 1.0, 0), "cycles"),
    (lambda: square(1.0, 1.0, 1.5), "cycles"),
    (lambda: square(1.0, 1.0, True), "cycles"),
    (lambda: square(math.nan, 1.0, 1), "amplitude"),
    (lambda: square(1.0, 1.0, 1, offset=math.inf), "offset"),
    (lambda: square(1.0, 0.0, 2), "period"),
])
def test_bad_schedules_name_the_argument(make, name: str) -> None:
    with pytest.raises(ParameterError, match=name):
        make()
