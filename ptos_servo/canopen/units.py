"""The drive's units and SI, in one place (pure).

Each conversion has one explicit source:

* position 0x6064 [increments] -> rad: ``2 pi / counts_per_rev``, counts_per_rev the
  increments per revolution of the joint -- the ``counts_per_rev`` parameter, or read from
  the drive: 0x608F position encoder resolution (sub 1 increments per sub 2 motor
  revolutions) times 0x6091 gear ratio (sub 1 motor revolutions per sub 2 shaft
  revolutions);
* velocity 0x606C [increments/s] -> rad/s by the same factor;
* torque 0x6071 / 0x6072 / 0x6077 [per mille of the rated torque 0x6076, which the drive
  states in mN m]: the current i_q [A] is the torque k_t i_q [N m] (k_t of the motor, the
  ``k_t`` parameter), so i_q -> 1000 k_t i_q / T_rated, rounded to the int16 set-point.

The rounding of every set-point is counted (:class:`TorqueSetpoints`): the largest
rounding error [A] and the set-points saturated at the int16 range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ptos_servo.validation import check_range

INT16_MAX = 32767
UINT16_MAX = 65535


def counts_per_rev_of(increments: int, motor_revs: int, gear_motor: int = 1,
                      gear_shaft: int = 1) -> float:
    """Increments per joint revolution from 0x608F (increments per ``motor_revs``) and
    0x6091 (``gear_motor`` motor revolutions per ``gear_shaft`` shaft revolutions)."""
    for name, value in (("0x608F:01 encoder increments", increments), ("0x608F:02 motor revolutions", motor_revs),
                        ("0x6091:01 gear motor revolutions", gear_motor), ("0x6091:02 gear shaft revolutions", gear_shaft)):
        check_range(name, value, 0, math.inf, low_open=True, integer=True)
    return increments / motor_revs * gear_motor / gear_shaft


@dataclass(frozen=True)
class DriveUnits:
    """One drive's unit set.

    Attributes:
        counts_per_rev: position increments per joint revolution [1/rev].
        rated_torque: 0x6076, the torque 1000 per mille stands for [N m].
        k_t: torque constant of the motor [N m/A] (i_q [A] -> torque).
    """

    counts_per_rev: float
    rated_torque: float
    k_t: float

    def __post_init__(self) -> None:
        check_range("counts_per_rev", self.counts_per_rev, 0.0, 1e12, low_open=True)
        check_range("rated_torque (0x6076)", self.rated_torque, 0.0, 1e6, low_open=True)
        check_range("k_t", self.k_t, 0.0, 1e3, low_open=True)

    @property
    def rad_per_count(self) -> float:
        """[rad] of one increment."""
        return 2.0 * math.pi / self.counts_per_rev

    def position(self, counts: int) -> float:
        """0x6064 [increments] -> joint angle [rad]."""
        return counts * self.rad_per_count

    def counts(self, angle: float) -> int:
        """Joint angle [rad] -> 0x6064 [increments] (floor: an incremental counter)."""
        return math.floor(angle / self.rad_per_count)

    def velocity(self, counts_per_s: int) -> float:
        """0x606C [increments/s] -> [rad/s]."""
        return counts_per_s * self.rad_per_count

    def counts_per_s(self, speed: float) -> int:
        """[rad/s] -> 0x606C [increments/s] (rounded)."""
        return round(speed / self.rad_per_count)

    @property
    def amps_per_permille(self) -> float:
        """i_q [A] of one per mille of the rated torque."""
        return self.rated_torque / (1000.0 * self.k_t)

    def current(self, permille: int) -> float:
        """0x6071 / 0x6077 [per mille] -> i_q [A]."""
        return permille * self.amps_per_permille

    def effort(self, permille: int) -> float:
        """0x6077 [per mille] -> torque [N m]."""
        return permille * self.rated_torque / 1000.0

    def permille(self, iq: float) -> float:
        """i_q [A] -> torque [per mille of rated], not rounded."""
        return iq / self.amps_per_permille

    def max_torque(self, current_limit: float) -> int:
        """0x6072 [per mille] for a peak current [A] (rounded down: never above the limit)."""
        check_range("current_limit", current_limit, 0.0, math.inf, low_open=True)
        value = math.floor(self.permille(current_limit))
        if value < 1 or value > UINT16_MAX:
            raise ValueError(f"current_limit = {current_limit} A is {value} per mille of the rated "
                             f"torque {self.rated_torque} N m: 0x6072 takes 1 ... {UINT16_MAX}")
        return value


class TorqueSetpoints:
    """i_q [A] -> the int16 target torque 0x6071, with the rounding counted."""

    def __init__(self, units: DriveUnits) -> None:
        self.units = units
        self.saturated = 0          # set-points beyond the int16 range
        self.largest_rounding = 0.0  # |i_q - the current the set-point stands for| [A]

    def __call__(self, iq: float) -> int:
        exact = self.units.permille(iq)
        value = round(exact)
        if abs(value) > INT16_MAX:
            self.saturated += 1
            value = INT16_MAX if value > 0 else -INT16_MAX
        else:
            self.largest_rounding = max(self.largest_rounding,
                                        abs(exact - value) * self.units.amps_per_permille)
        return value
