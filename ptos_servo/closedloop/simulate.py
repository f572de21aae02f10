"""Offline closed loop: a sampled position controller on any :class:`ptos_sim.plant.Plant`.

The controller is the PTOS controller by default, or any object with the
:class:`SampledController` interface (e.g. the cascade baseline of
:mod:`ptos_servo.core.baseline`).

Sample timing: at t_k = k T the controller reads the encoder y_meas(t_k), computes u_k and
the plant holds u_k over [t_k, t_k + T). No computation delay is modelled (the control is
taken as computed instantly, as in the paper's Simulink study); the paper's Table 2 is
reproduced this way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from ptos_servo.core.baseline import CascadeController, CascadeParams
from ptos_servo.core.controller import ControlOutput, PtosController
from ptos_servo.core.params import PtosParams
from ptos_servo.validation import check_range
from ptos_sim.plant import Plant

Setpoint = float | Callable[[float], float]


class SampledController(Protocol):
    """What :func:`simulate` needs of a controller (PtosController, CascadeController)."""

    def reset(self, y0: float) -> None:
        """Start at rest at position y0 [rad]."""

    def step(self, y: float, r: float) -> ControlOutput:
        """One sample: measured position y [rad], set-point r [rad] -> control output."""


def make_controller(params: PtosParams | CascadeParams) -> SampledController:
    """The controller the parameters describe: CascadeController or PtosController."""
    if isinstance(params, CascadeParams):
        return CascadeController(params)
    return PtosController(params)


@dataclass(frozen=True)
class Trace:
    """A closed-loop record sampled at the controller instants t_k (SI units).

    y, v, d are the plant's true position [rad], speed [rad/s] and disturbance [A] at t_k;
    y_meas the encoder reading; u the saturated control [A] held over [t_k, t_k + T) ; u_unsat the law before saturation; mode
    the :class:`~ptos_servo.core.controller.Mode` values.
    """

    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    y_meas: np.ndarray
    v: np.ndarray
    v_hat: np.ndarray
    d: np.ndarray
    d_hat: np.ndarray
    u: np.ndarray
    u_unsat: np.ndarray
    mode: np.ndarray


def simulate(
    params: PtosParams | CascadeParams,
    plant: Plant,
    setpoint: Setpoint,
    duration: float,
    *,
    controller: SampledController | None = None,
) -> Trace:
    """Run the closed loop for ``duration`` [s] from the plant's current state.

    Args:
        params: controller parameters (sample period T); they choose the default controller.
        plant: any Plant; it is not reset, its current state is the initial state.
        setpoint: r [rad], constant or a function of the time since the start [s].
        duration: simulated time [s]; round(duration / T) samples are taken.
        controller: an existing controller to continue with; default: a new one reset at the
            plant's encoder position.
    """
    check_range("duration", duration, 0.0, low_open=True)
    T = params.T
    n = max(1, int(round(duration / T)))
    if controller is None:
        controller = make_controller(params)
        controller.reset(plant.encoder_position())
    r_of_t = setpoint if callable(setpoint) else (lambda _t, _r=float(setpoint): _r)
    cols = np.empty((11, n))
    t0 = plant.time
    step = controller.step
    for k in range(n):
        t = plant.time - t0
        y_meas = plant.encoder_position()
        r = float(r_of_t(t))
        out = step(y_meas, r)
        applied = out.u_applied
        cols[:, k] = (
            t, r, plant.position, y_meas, plant.speed, out.v_hat, plant.disturbance,
            out.d_hat, applied, out.u_unsaturated, int(out.mode),
        )
        plant.advance(applied, T)
    t_, r_, y, y_meas_, v, v_hat, d, d_hat, u, u_unsat, mode = cols
    return Trace(t_, r_, y, y_meas_, v, v_hat, d, d_hat, u, u_unsat, mode.astype(np.int8))
