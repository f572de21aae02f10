"""Design parameters of the robust PTOS controller and the gains derived from them.

Gains per (5)-(6) and (8) of Cheng & Hu (2014), speed-constraint distances per (19)-(20);
see the equations sheet. SI units: rad, rad/s, A, s; ``b`` in rad/(s^2 A).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Mapping

from ptos_servo.errors import ParameterError
from ptos_servo.validation import spec_field

#: Observer variants: ``"zoh"`` is designed on the exact zero-order-hold model of the sampled
#: plant; ``"paper"`` is the continuous reduced-order observer (10)/(23) discretised.
OBSERVER_VARIANTS: tuple[str, ...] = ("zoh", "paper")

#: Largest observer bandwidth relative to the sampling rate: omega_o <= 2*pi / (10 T), i.e. the
#: observer poles at most a tenth of the sampling frequency, the usual bound for a sampled
#: design to behave like its continuous counterpart (at T = 2 ms: omega_o <= 314 rad/s).
OMEGA_O_SAMPLING_FRACTION = 0.1

#: Section of the ROS-style parameter file that holds the controller's parameters.
YAML_SECTION: tuple[str, str] = ("controller", "ros__parameters")


def _require(name: str, value: float, ok: bool, allowed: str) -> None:
    if not ok:
        raise ParameterError(f"{name} = {value!r} is outside the allowed range {allowed}")


@dataclass(frozen=True)
class PtosParams:
    """Robust PTOS design (Section 5 of the paper: the rig's values are the defaults).

    Attributes:
        b: plant gain of (1), rad/(s^2 A) (b = k_t / J).
        u_max: actuator saturation of (2), A.
        zeta: damping of the PTOS linear zone, (6).
        y_l: half width of the linear zone, rad, (4).
        alpha: acceleration discount factor in (0, 1), (4).
        T: controller sample period, s.
        omega_o: observer pole radius (Butterworth pair), rad/s, (23).
        v_max: speed constraint v_m, rad/s; ``math.inf`` disables speed regulation, (19)-(21).
        k_p: speed-regulation gain of (21), A s/rad.
        observer: ``"zoh"`` or ``"paper"``, see :mod:`ptos_servo.core.observer`.
        input_delay: time from the sample to the command taking effect that the observer and
            the speed prediction model, s, 0 <= input_delay < T (0: at the sample).
    """

    b: float = 1120.0
    u_max: float = 1.5
    zeta: float = 0.8
    y_l: float = 1.2
    alpha: float = 0.95
    T: float = 0.002
    omega_o: float = 110.0
    v_max: float = math.inf
    k_p: float = 0.1
    observer: str = "zoh"
    input_delay: float = spec_field(
        0.0, "input delay tau modelled by the observer and the speed prediction: the command "
        "acts tau after its sample (exact discretisation); 0 <= tau < T", "s", low=0.0, high=1.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "observer":
                continue
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{f.name} = {value!r} must be a number")
            object.__setattr__(self, f.name, float(value))
            if math.isnan(value) or (math.isinf(value) and f.name != "v_max"):
                allowed = "(0, inf]" if f.name == "v_max" else "finite"
                raise ParameterError(f"{f.name} = {value!r} is outside the allowed range {allowed}")
        for name in ("b", "u_max", "zeta", "y_l", "T", "k_p"):
            value = getattr(self, name)
            _require(name, value, value > 0.0, "(0, inf)")
        _require("alpha", self.alpha, 0.0 < self.alpha < 1.0, "(0, 1)")
        _require("v_max", self.v_max, self.v_max > 0.0, "(0, inf] (inf disables the limit)")
        omega_o_max = OMEGA_O_SAMPLING_FRACTION * 2.0 * math.pi / self.T
        _require(
            "omega_o",
            self.omega_o,
            0.0 < self.omega_o <= omega_o_max,
            f"(0, {omega_o_max:.6g}] (at most a tenth of the sampling rate 2*pi/T for T = {self.T})",
        )
        _require("input_delay", self.input_delay, 0.0 <= self.input_delay < self.T,
                 f"[0, T) = [0, {self.T:.6g}) (the delay of a command must be shorter than a sample)")
        if self.input_delay > 0.0 and self.observer != "zoh":
            raise ParameterError("input_delay > 0 needs observer = 'zoh' (the paper's variant "
                                 "has no delay model)")
        if self.observer not in OBSERVER_VARIANTS:
            raise ParameterError(
                f"observer = {self.observer!r} is outside the allowed values {OBSERVER_VARIANTS}"
            )

    # --- derived gains (5)-(6), (8) -------------------------------------------------------
    @property
    def k1(self) -> float:
        """Position gain of the linear zone, k1 = 2 alpha u_max zeta^2 / y_l [A/rad]."""
        return 2.0 * self.alpha * self.u_max * self.zeta**2 / self.y_l

    @property
    def k2(self) -> float:
        """Velocity gain, k2 = 2 zeta sqrt(k1 / b) [A s/rad]."""
        return 2.0 * self.zeta * math.sqrt(self.k1 / self.b)

    @property
    def J_p(self) -> float:
        """Offset of the nonlinear branch of f_p, J_p = y_l k1 / k2 [rad/s], (5)."""
        return self.y_l * self.k1 / self.k2

    @property
    def omega_n(self) -> float:
        """Natural frequency of the linear zone, omega_n = sqrt(b k1) [rad/s], (8)."""
        return math.sqrt(self.b * self.k1)

    # --- speed constraint (19)-(20) -------------------------------------------------------
    @property
    def r_m(self) -> float:
        """Longest time-optimal stroke staying below v_max, r_m = v_m^2/(b u_max) [rad], (19)."""
        return self.v_max**2 / (self.b * self.u_max)

    @property
    def r_hat_m(self) -> float:
        """The same with the discounted acceleration, v_m^2/(b alpha u_max) [rad], (19)."""
        return self.v_max**2 / (self.b * self.alpha * self.u_max)

    @property
    def e_m(self) -> float:
        """Distance reserved for braking, e_m = v_m^2/(2 b alpha u_max) + y_l [rad], (20)."""
        return self.v_max**2 / (2.0 * self.b * self.alpha * self.u_max) + self.y_l

    @property
    def speed_limited(self) -> bool:
        """True when a finite v_max enables the speed-regulation stage."""
        return math.isfinite(self.v_max)

    # --- construction -----------------------------------------------------------------
    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "PtosParams":
        """Build from a flat mapping of field names; unknown keys raise ParameterError.

        ``v_max`` may be given as ``null``/``None``, ``inf`` or ``".inf"`` to disable the limit.
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParameterError(f"unknown parameter(s) {unknown}; allowed: {sorted(known)}")
        kwargs = dict(values)
        if "v_max" in kwargs and (kwargs["v_max"] is None or kwargs["v_max"] in ("inf", ".inf")):
            kwargs["v_max"] = math.inf
        return cls(**kwargs)

    @classmethod
    def from_yaml(cls, path: str | Path) -> "PtosParams":
        """Read the ``controller: ros__parameters:`` section of a ROS-style parameter file."""
        import yaml

        try:
            document = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError) as exc:
            raise ParameterError(f"cannot read parameter file {path}: {exc}") from exc
        section: Any = document
        for key in YAML_SECTION:
            if not isinstance(section, Mapping) or key not in section:
                raise ParameterError(f"{path}: missing section {'.'.join(YAML_SECTION)}")
            section = section[key]
        if not isinstance(section, Mapping):
            raise ParameterError(f"{path}: {'.'.join(YAML_SECTION)} is not a mapping")
        return cls.from_mapping(section)

    def replace(self, **changes: Any) -> "PtosParams":
        """A validated copy with some fields changed."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values.update(changes)
        return type(self).from_mapping(values)
