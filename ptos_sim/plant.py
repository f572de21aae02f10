"""The interface every simulated plant implements (double integrator, PMSM).

A plant is advanced by the position controller's sample period with the control input
(the q-axis current reference i_q* [A]) held constant over the interval, as a drive's
zero-order hold does. The controller only ever sees :meth:`Plant.encoder_position`.
"""

from __future__ import annotations

from typing import Mapping, Protocol, runtime_checkable


@runtime_checkable
class Plant(Protocol):
    """A simulated servo axis driven by a current reference."""

    @property
    def time(self) -> float:
        """Simulated time since the last :meth:`reset` [s]."""

    @property
    def position(self) -> float:
        """True rotor position y = theta_r [rad]."""

    @property
    def speed(self) -> float:
        """True rotor speed v = omega_r [rad/s]."""

    @property
    def disturbance(self) -> float:
        """True lumped input disturbance d in the units of u [A], per (1)-(2) and (22)."""

    def reset(self, position: float = 0.0, speed: float = 0.0) -> None:
        """Return to rest (or the given state) at time 0."""

    def advance(self, iq_ref: float, duration: float) -> None:
        """Hold the current reference ``iq_ref`` [A] for ``duration`` [s] and integrate."""

    def encoder_position(self) -> float:
        """The measured position [rad]: the true one after quantisation (and noise)."""

    def state(self) -> Mapping[str, float]:
        """A snapshot for the MotorState message: angle, speed, iq, id, uq, ud,
        electrical_angle, load_torque, disturbance (SI units; zeros where a plant has no
        such quantity, e.g. the double integrator's voltages)."""
