"""A batch of PMSM drives stepped together as numpy arrays (parameter sweeps).

:class:`PmsmBatch` runs N motors, each with its own :class:`~ptos_sim.params.PmsmConfig`
(motor, current-loop gains, load), through the *same* code as the single
:class:`~ptos_sim.pmsm.PmsmPlant` (:func:`ptos_sim.current_loop.run_ticks` is written with
arithmetic only): every state variable is an array of shape (N,), and a coefficient
that is equal for all motors stays a float. All motors share one clock, so their current
loops must run at the same f_s. Properties return arrays.

The encoder is quantisation only plus optional noise from one ``numpy`` generator seeded
with the first motor's seed, so noisy readings differ from a single plant's sequence.
"""

from __future__ import annotations

from typing import Any, Sequence, TypeVar

import numpy as np

from ptos_servo.errors import ParameterError
from ptos_sim.current_loop import DriveState, LoopCoefficients
from ptos_sim.load import LoadFunction
from ptos_sim.motor import MotorCoefficients
from ptos_sim.params import PmsmConfig
from ptos_sim.pmsm import PmsmPlant, external_torque

Coefficients = TypeVar("Coefficients", MotorCoefficients, LoopCoefficients)


def stack(rows: Sequence[Coefficients]) -> Coefficients:
    """Column-wise stack of per-motor coefficient tuples: a float where all are equal, else
    an array of shape (N,)."""
    columns = []
    for values in zip(*rows):
        first = values[0]
        columns.append(float(first) if all(v == first for v in values) else np.array(values))
    return type(rows[0])(*columns)


class PmsmBatch(PmsmPlant):
    """N PMSM drives as arrays. ``load``: None (each config's ``load_torque``), torques [N·m]
    of shape (N,) or scalar, or a function (t, ω_r array) -> T_L array."""

    def __init__(
        self,
        configs: Sequence[PmsmConfig],
        load: float | Sequence[float] | np.ndarray | LoadFunction | None = None,
        substeps: int = 1,
        speed_held: bool = False,
    ) -> None:
        if len(configs) == 0:
            raise ParameterError("a batch needs at least one motor configuration")
        rates = {c.current_loop.f_s for c in configs}
        if len(rates) != 1:
            raise ParameterError(f"current_loop.f_s = {sorted(rates)}: must be equal in a batch")
        super().__init__(configs[0], 0.0, substeps, speed_held)
        self.configs = tuple(configs)
        self.size = n = len(configs)
        motors = [c.motor for c in configs]
        self._motor = stack([MotorCoefficients.of(m) for m in motors])
        if self.speed_held:
            self._motor = self._motor.with_speed_held()
        self._loop = stack([LoopCoefficients.of(c.current_loop, c.motor) for c in configs])
        # the scalar plant's coefficients, one per motor (the batch plant vectorises it)
        self._k_t = np.array([m.k_t for m in motors])  # type: ignore[assignment]
        self._k_b = np.array([m.k_b for m in motors])  # type: ignore[assignment]
        self._psi = np.array([m.psi for m in motors])  # type: ignore[assignment]
        self._pole_pairs = np.array([m.pole_pairs for m in motors], dtype=float)  # type: ignore[assignment]
        self._resolution = np.array([c.encoder.resolution for c in configs])
        self._noise_std = np.array([c.encoder.noise_std for c in configs])
        self._seed = configs[0].encoder.seed
        if load is None:
            load = np.array([c.load_torque for c in configs])
        if callable(load):
            self.load = load
        else:
            torques = np.broadcast_to(np.asarray(load, dtype=float), (n,)).copy()
            if not np.all(np.isfinite(torques)):
                raise ParameterError(f"load torques {torques}: must be finite")
            self.load = lambda t, omega_r: torques
        coulomb = np.array([m.coulomb for m in motors])
        self._torque = external_torque(self.load, coulomb, np.sign)
        self.reset()

    def reset(self, position: Any = 0.0, speed: Any = 0.0) -> None:
        """All motors at ``position`` [rad] and ``speed`` [rad/s] (scalars or (N,) arrays)."""
        n = self.size
        theta = self._vector("position", position, n)
        omega = self._vector("speed", speed, n)
        zeros = [np.zeros(n) for _ in range(9)]
        self._x = DriveState(theta, omega, *zeros)
        self._ticks = 0
        self._requested = 0.0
        self._rng = np.random.default_rng(self._seed)

    @staticmethod
    def _vector(name: str, value: Any, n: int) -> np.ndarray:
        v = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
        if not np.all(np.isfinite(v)):
            raise ParameterError(f"{name} = {value!r}: must be finite")
        return v

    def advance(self, iq_ref: Any, duration: float) -> None:
        """Hold i_q* = ``iq_ref`` [A] (scalar or shape (N,)) for ``duration`` [s]."""
        ref = iq_ref if np.isscalar(iq_ref) else self._vector("iq_ref", iq_ref, self.size)
        if np.isscalar(ref) and not np.isfinite(ref):
            raise ParameterError(f"iq_ref = {iq_ref!r}: must be finite")
        self._advance(float(iq_ref) if np.isscalar(ref) else ref, duration)  # scalar: ref is iq_ref

    def encoder_position(self) -> np.ndarray:  # type: ignore[override]  # one per motor
        """The encoders' readings [rad]: floor to whole counts of θ_r plus optional noise."""
        theta = self._x.theta
        if np.any(self._noise_std > 0.0):
            theta = theta + self._rng.normal(0.0, 1.0, self.size) * self._noise_std
        return np.floor(theta / self._resolution) * self._resolution
