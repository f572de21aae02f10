"""Incremental optical encoder: quantisation to whole counts, optional seeded noise.

The rig's encoder has 2500 lines; quadrature decoding gives 4 edges a line, so
10 000 counts/rev, one count = 2π/10 000 ≈ 0.628 mrad. The counter reads the number of
edges passed, i.e. the angle rounded *down* to a whole count:

    y_meas = Δ · floor((θ_r + n) / Δ),   Δ = 2π / counts_per_rev,   n ~ N(0, noise_std²)

so |θ_r − y_meas| < Δ without noise. The noise (default off) is drawn from a
:class:`random.Random` seeded with ``EncoderParams.seed``, so runs are reproducible.
"""

from __future__ import annotations

import math
import random

from ptos_sim.params import EncoderParams


class Encoder:
    """Turns the true rotor angle [rad] into the measured one [rad]."""

    def __init__(self, params: EncoderParams | None = None) -> None:
        self.params = params or EncoderParams()
        self._resolution = self.params.resolution
        self._rng = random.Random(self.params.seed)

    def reset(self) -> None:
        """Restart the noise sequence from the seed."""
        self._rng = random.Random(self.params.seed)

    def counts(self, theta: float) -> int:
        """The counter value for the true angle ``theta`` [rad]."""
        if self.params.noise_std > 0.0:
            theta += self._rng.gauss(0.0, self.params.noise_std)
        return math.floor(theta / self._resolution)

    def measure(self, theta: float) -> float:
        """The measured angle [rad] for the true angle ``theta`` [rad]."""
        return self.counts(theta) * self._resolution
