"""Load torque profiles T_L(t, ω_r) [N·m] for the PMSM plant.

A load acts on the rotor in (22) as ω̇_r = (k_t i_q − k_b ω_r − T_L)/J and appears in the
controller's model (1) as the input disturbance d = −(k_b ω_r + T_L)/k_t [A]. The plant
samples the load once per current-loop period (50 µs), so a step takes effect at the
first period starting at or after its time.

Every profile is a callable ``(t, omega_r) -> T_L``; a plain function of (t, ω_r) can be
used directly. The profiles return floats; a batch may pass array speeds to a user function.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

from ptos_servo.errors import ParameterError
from ptos_sim.params import check_range

#: The load interface: T_L [N·m] as a function of time [s] and rotor speed [rad/s].
LoadFunction = Callable[[float, Any], Any]


@dataclass(frozen=True)
class ConstantLoad:
    """T_L(t, ω_r) = torque [N·m] for all t."""

    torque: float = 0.0

    def __post_init__(self) -> None:
        check_range("load_torque", self.torque, -1e3, 1e3)

    def __call__(self, t: float, omega_r: Any) -> float:
        return self.torque


@dataclass(frozen=True)
class StepLoad:
    """T_L = initial for t < times[0], then levels[i] for times[i] ≤ t < times[i+1] [N·m]."""

    initial: float = 0.0
    times: Sequence[float] = field(default_factory=tuple)
    levels: Sequence[float] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        check_range("load_torque", self.initial, -1e3, 1e3)
        if len(self.times) != len(self.levels):
            raise ParameterError(
                f"load steps: {len(self.times)} times but {len(self.levels)} levels"
            )
        for i, (t, level) in enumerate(zip(self.times, self.levels)):
            check_range(f"load step time[{i}]", t, 0.0, 1e9)
            check_range(f"load step level[{i}]", level, -1e3, 1e3)
        if any(b <= a for a, b in zip(self.times, self.times[1:])):
            raise ParameterError(f"load step times {list(self.times)}: must increase strictly")
        object.__setattr__(self, "times", tuple(float(t) for t in self.times))
        object.__setattr__(self, "levels", tuple(float(v) for v in self.levels))

    def __call__(self, t: float, omega_r: Any) -> float:
        i = bisect.bisect_right(self.times, t)
        return self.initial if i == 0 else self.levels[i - 1]


def as_load(load: float | LoadFunction | None) -> LoadFunction:
    """A number becomes a :class:`ConstantLoad`; None no load; a callable is used as is."""
    if load is None:
        return ConstantLoad(0.0)
    if callable(load):
        return load
    if isinstance(load, (int, float)) and not isinstance(load, bool) and math.isfinite(load):
        return ConstantLoad(float(load))
    raise ParameterError(f"load = {load!r}: must be a torque [N·m] or a function (t, omega_r)")
