"""Extended state observer for velocity v and lumped disturbance d, (9)-(10), (23).

The plant (1)-(2) with the disturbance as an extra state (d' = 0), measured position y only.
The reduced-order observer estimates w = [v, d]. Both variants run at the controller's
sample period T and reduce to the same recursion, evaluated with plain floats::

    w_hat[k] = F w_hat[k-1] + G u[k-1] + H (y[k] - y[k-1])

where u[k-1] is the (saturated) control held over [t_{k-1}, t_k). The estimate at t_k uses
the measurement y[k] of the same instant (a "current" observer, no extra delay).

``"zoh"`` -- designed on the exact zero-order-hold model of the sampled plant::

    y+ = y + T v + b T^2/2 (u + d),   v+ = v + b T (u + d),   d+ = d

i.e. with x = [y; w]: y+ = y + A12 w + B1 u, w+ = A22 w + B2 u, A12 = [T, bT^2/2],
A22 = [[1, bT], [0, 1]], B1 = bT^2/2, B2 = [bT, 0]. The observer
w_hat+ = A22 w_hat + B2 u + L (y+ - y - A12 w_hat - B1 u) has error dynamics
(A22 - L A12); L places its two poles at z = exp(s T) for the continuous Butterworth pair
s = omega_o (-1 +- j) / sqrt(2) of (23). So F = A22 - L A12, G = B2 - L B1, H = L.
Under a known input and constant d it is exact after its transient (no bias).

``"paper"`` -- the paper's continuous reduced-order observer (10) with the gain of (23),
L = -[sqrt(2) omega_o, omega_o^2 / b]:  x_v' = M x_v + B2c sat(u) - M L y,  w_hat = x_v - L y,
M = A22c + L A12c = [[-sqrt(2) omega_o, b], [-omega_o^2/b, 0]], B2c = [b, 0]. Discretised
exactly (matrix exponential) with y and sat(u) held constant over each sample at their
values at t_{k-1} (MATLAB's c2d 'zoh' of the observer); then F = e^{MT},
G = int_0^T e^{Ms} ds B2c, H = -L. Holding y constant while the true y moves delays it by
about T/2, which leaves a bias: to first order in T, at constant speed v,
v_hat - v = (sqrt(2) omega_o T / 2) v (15.6 % at the paper's values) and
d_hat - d = (omega_o^2 T / (2 b)) v; the settling of Table 2 is about 50 % slower with it.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from ptos_servo.core.params import PtosParams

Matrices = tuple[tuple[float, float, float, float], tuple[float, float], tuple[float, float]]


def butterworth_poles(omega_o: float) -> tuple[complex, complex]:
    """The continuous Butterworth pair of radius omega_o [rad/s]: omega_o (-1 +- j)/sqrt(2)."""
    s = omega_o * complex(-1.0, 1.0) / math.sqrt(2.0)
    return s, s.conjugate()


def zoh_design(b: float, T: float, omega_o: float) -> Matrices:
    """(F, G, H) of the observer designed on the exact ZOH model, poles z = exp(s T)."""
    a12 = np.array([[T, b * T * T / 2.0]])
    a22 = np.array([[1.0, b * T], [0.0, 1.0]])
    b1 = b * T * T / 2.0
    b2 = np.array([b * T, 0.0])
    z1, z2 = (np.exp(s * T) for s in butterworth_poles(omega_o))
    # desired characteristic polynomial z^2 + c1 z + c0 of F = A22 - L A12
    c1 = float(-(z1 + z2).real)
    c0 = float((z1 * z2).real)
    # det(zI - A22 + L A12) expanded for L = [l1, l2]:
    #   z^2 + (l1 T + l2 bT^2/2 - 2) z + (1 - l1 T + l2 bT^2/2)
    l_sum = c1 + 2.0  # l1 T + l2 bT^2/2
    l_diff = 1.0 - c0  # l1 T - l2 bT^2/2
    gain = np.array([(l_sum + l_diff) / (2.0 * T), (l_sum - l_diff) / (b * T * T)])
    f = a22 - np.outer(gain, a12)
    g = b2 - gain * b1
    return _as_floats(f, g, gain)


def paper_design(b: float, T: float, omega_o: float) -> Matrices:
    """(F, G, H) of the paper's continuous observer (10)/(23), ZOH-discretised in y and u."""
    gain = np.array([-math.sqrt(2.0) * omega_o, -(omega_o**2) / b])
    m = np.array([[-math.sqrt(2.0) * omega_o, b], [-(omega_o**2) / b, 0.0]])
    augmented = np.zeros((3, 3))
    augmented[:2, :2] = m
    augmented[:2, 2] = [b, 0.0]
    phi = expm(augmented * T)
    return _as_floats(phi[:2, :2], phi[:2, 2], -gain)


def _as_floats(f: np.ndarray, g: np.ndarray, h: np.ndarray) -> Matrices:
    return (
        (float(f[0, 0]), float(f[0, 1]), float(f[1, 0]), float(f[1, 1])),
        (float(g[0]), float(g[1])),
        (float(h[0]), float(h[1])),
    )


_DESIGNS = {"zoh": zoh_design, "paper": paper_design}


def observer_matrices(params: PtosParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(F, G, H) of the recursion w_hat[k] = F w_hat[k-1] + G u[k-1] + H (y[k] - y[k-1])
    for ``params`` (b, T, omega_o, observer variant), as arrays (2x2, 2, 2)."""
    (f00, f01, f10, f11), g, h = _DESIGNS[params.observer](params.b, params.T, params.omega_o)
    return np.array([[f00, f01], [f10, f11]]), np.array(g), np.array(h)


def delayed_observer_matrices(params: PtosParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(F, G0, G1, H) of w_hat[k] = F w_hat[k-1] + G0 u[k-1] + G1 u[k-2] + H (y[k] - y[k-1]).

    G1 = 0: the command is taken to act at its sample."""
    f, g, h = observer_matrices(params)
    return f, g, np.zeros(2), h


class ExtendedStateObserver:
    """Discrete reduced-order ESO: position samples in, (v_hat [rad/s], d_hat [A]) out."""

    __slots__ = ("_f", "_g", "_h", "_b", "_T", "v_hat", "d_hat", "_y_prev", "variant")

    def __init__(self, params: PtosParams, y0: float = 0.0) -> None:
        self.v_hat = 0.0
        self.d_hat = 0.0
        self._y_prev = float(y0)
        self.configure(params)

    def configure(self, params: PtosParams) -> None:
        """Adopt the design of ``params`` (b, T, omega_o, observer) keeping the estimates."""
        self.variant = params.observer
        self._f, self._g, self._h = _DESIGNS[params.observer](params.b, params.T, params.omega_o)
        self._b = params.b
        self._T = params.T

    @property
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F, G, H) of the recursion as arrays (for analysis and tests)."""
        f00, f01, f10, f11 = self._f
        return np.array([[f00, f01], [f10, f11]]), np.array(self._g), np.array(self._h)

    def reset(self, y: float, v_hat: float = 0.0, d_hat: float = 0.0) -> None:
        """Start from position y [rad] with the given estimates (default: at rest, d = 0)."""
        self._y_prev = float(y)
        self.v_hat = float(v_hat)
        self.d_hat = float(d_hat)

    @property
    def position(self) -> float:
        """The last position the observer was fed (or predicted) [rad]."""
        return self._y_prev

    def predicted_position(self, u_applied: float) -> float:
        """One-sample prediction of y by the ZOH model from the estimates and u [A]."""
        T = self._T
        return self._y_prev + T * self.v_hat + 0.5 * self._b * T * T * (u_applied + self.d_hat)

    def update(self, y: float | None, u_applied: float) -> tuple[float, float]:
        """Advance one sample: y = y[k] [rad] (None: lost, use the model's prediction) and
        u_applied = the saturated control held over the last sample [A]; returns (v_hat, d_hat).
        """
        if y is None:
            y = self.predicted_position(u_applied)
        f00, f01, f10, f11 = self._f
        dy = y - self._y_prev
        v, d = self.v_hat, self.d_hat
        self.v_hat = f00 * v + f01 * d + self._g[0] * u_applied + self._h[0] * dy
        self.d_hat = f10 * v + f11 * d + self._g[1] * u_applied + self._h[1] * dy
        self._y_prev = y
        return self.v_hat, self.d_hat
