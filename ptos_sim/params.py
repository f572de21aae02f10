"""Parameters of the simulated PMSM drive: motor (22), current loops (Table 1), encoder.

Frozen dataclasses that validate themselves; the paper's rig (Section 5, motor 60CB020C)
is the default. The paper gives no stator resistance, inductance, flux linkage or bus
voltage; the defaults below are values typical of a 60 mm, 200 W, 220 V AC servo motor
and are *assumptions* of this simulator (also stated in ``config/pmsm_60cb020c.yaml``):

* R_s = 5.8 Ω per phase, L_d = L_q = 11 mH (electrical time constant L/R ≈ 1.9 ms);
* ψ = k_t / (1.5 p) = 0.1187 V·s/rad (amplitude-invariant dq transform, so the torque of
  (22) is T = 1.5 p ψ i_q = k_t i_q);
* V_dc = 311 V (rectified 220 V mains), so the SVPWM linear range is |u_dq| ≤ V_dc/√3;
* k_b = 0 and no Coulomb friction, as the paper assumes for its experiments.

SI units throughout (rad, rad/s, A, V, Ω, H, N·m, s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

from ptos_servo.errors import ParameterError
from ptos_servo.paramfile import node_section, unknown_names
from ptos_servo.validation import check_range, spec_field, validate_fields

__all__ = ["CurrentLoopParams", "EncoderParams", "MotorParams", "PmsmConfig", "YAML_NODE",
           "check_range"]  # check_range: imported from here by pmsm, load, stepping

#: The ROS node name whose ``ros__parameters`` section :meth:`PmsmConfig.from_yaml` reads.
YAML_NODE = "simulator"

#: Every plant constant needs a restart of the simulator (only the load is changeable).
_RO = True


@dataclass(frozen=True)
class MotorParams:
    """The surface-mounted PMSM of (22) with the rig's constants (Section 5).

    θ̇_r = ω_r,  ω̇_r = (k_t i_q − k_b ω_r − T_f − T_L)/J,
    i̇_q = (U_q − R_s i_q − ω L_d i_d − ω ψ)/L_q,  i̇_d = (U_d − R_s i_d + ω L_q i_q)/L_d,
    ω = p ω_r. The torque k_t i_q (no reluctance term) is exact for L_d = L_q (default).
    Units: k_t [N·m/A], b [rad/s² per A], R_s [Ω], L_d, L_q [H], k_b [N·m·s/rad],
    coulomb [N·m], v_dc [V]; R_s, L_d, L_q and v_dc are ASSUMED (not given in the paper).
    """

    pole_pairs: int = spec_field(4, "pole pairs p of (22)", "", low=1, high=100, read_only=_RO)
    k_t: float = spec_field(0.712, "torque constant k_t of (22)", "N m/A",
                            low=0.0, high=100.0, low_open=True, read_only=_RO)
    b: float = spec_field(1120.0, "plant gain b = k_t / J of (1), identified on the rig "
                          "(sets the inertia J)", "rad/(s^2 A)",
                          low=0.0, high=1e6, low_open=True, read_only=_RO)
    R_s: float = spec_field(5.8, "stator resistance per phase R_s of (22) (ASSUMED)", "ohm",
                            low=0.0, high=1e3, low_open=True, read_only=_RO)
    L_d: float = spec_field(0.011, "d-axis inductance L_d of (22) (ASSUMED)", "H",
                            low=0.0, high=10.0, low_open=True, read_only=_RO)
    L_q: float = spec_field(0.011, "q-axis inductance L_q of (22) (ASSUMED)", "H",
                            low=0.0, high=10.0, low_open=True, read_only=_RO)
    k_b: float = spec_field(0.0, "viscous friction k_b of (22) (the paper takes 0)", "N m s/rad",
                            low=0.0, high=100.0, read_only=_RO)
    coulomb: float = spec_field(0.0, "Coulomb friction magnitude T_c", "N m",
                                low=0.0, high=100.0, read_only=_RO)
    v_dc: float = spec_field(311.0, "DC-bus voltage V_dc (ASSUMED: rectified 220 V mains)", "V",
                             low=0.0, high=1e5, low_open=True, read_only=_RO)

    def __post_init__(self) -> None:
        validate_fields(self)

    @property
    def psi(self) -> float:
        """Permanent-magnet flux linkage ψ = k_t / (1.5 p) [V·s/rad] (amplitude-invariant dq)."""
        return self.k_t / (1.5 * self.pole_pairs)

    @property
    def J(self) -> float:
        """Total inertia J = k_t / b [kg·m²] (≈ 6.36e-4 for the rig)."""
        return self.k_t / self.b

    @property
    def u_dq_max(self) -> float:
        """Largest dq voltage magnitude of linear SVPWM, V_dc/√3 [V]."""
        return self.v_dc / math.sqrt(3.0)


def _gain(default: float, what: str) -> Any:
    return spec_field(default, f"{what} (Table 1)", "V/A", low=0.0, high=1e4, read_only=_RO)


@dataclass(frozen=True)
class CurrentLoopParams:
    """Discrete PID current loops at f_s (Table 1), in V/A per sample.

    u_k = k_p e_k + k_i Σ_{j≤k} e_j + k_d (e_k − e_{k−1}) for each axis (see
    :mod:`ptos_sim.current_loop` for why Table 1's k_i, k_d are per-sample gains).
    """

    kp_q: float = _gain(19.053, "i_q PID proportional gain")
    ki_q: float = _gain(0.1905, "i_q PID integral gain per sample")
    kd_q: float = _gain(18.1, "i_q PID derivative gain per sample")
    kp_d: float = _gain(43.301, "i_d PID proportional gain")
    ki_d: float = _gain(0.1443, "i_d PID integral gain per sample")
    kd_d: float = _gain(0.0, "i_d PID derivative gain per sample")
    f_s: float = spec_field(20000.0, "current-loop sampling and PWM frequency f_s", "Hz",
                            low=100.0, high=1e6, read_only=_RO)
    anti_windup: bool = spec_field(True, "conditional integration while the inverter limits "
                                   "the voltage vector", read_only=_RO)
    decoupling: bool = spec_field(False, "dq feed-forward decoupling (off in the paper)",
                                  read_only=_RO)

    def __post_init__(self) -> None:
        validate_fields(self)

    @property
    def period(self) -> float:
        """Current-loop sample period T_s = 1/f_s [s] (50 µs by default)."""
        return 1.0 / self.f_s


@dataclass(frozen=True)
class EncoderParams:
    """Incremental encoder: 2500 lines × 4 (quadrature) = 10 000 counts/rev by default."""

    counts_per_rev: int = spec_field(10000, "encoder counts per revolution (2500 lines x 4)", "",
                                     low=1, high=2**31, read_only=_RO)
    noise_std: float = spec_field(0.0, "standard deviation of Gaussian angle noise before "
                                  "quantisation", "rad", low=0.0, high=1.0, read_only=_RO)
    seed: int = spec_field(0, "seed of the encoder noise", "", low=0, high=2**32 - 1,
                           read_only=_RO)

    def __post_init__(self) -> None:
        validate_fields(self)

    @property
    def resolution(self) -> float:
        """Angle of one count, 2π / counts_per_rev [rad]."""
        return 2.0 * math.pi / self.counts_per_rev


@dataclass(frozen=True)
class PmsmConfig:
    """Everything the PMSM plant needs; read from YAML with :meth:`from_yaml`."""

    motor: MotorParams = field(default_factory=MotorParams)
    current_loop: CurrentLoopParams = field(default_factory=CurrentLoopParams)
    encoder: EncoderParams = field(default_factory=EncoderParams)
    load_torque: float = spec_field(0.0, "constant load torque T_L of (22) (also settable on "
                                    "topic load_torque)", "N m", low=-1e3, high=1e3)

    def __post_init__(self) -> None:
        validate_fields(self)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "PmsmConfig":
        """Build from ``{motor: {...}, current_loop: {...}, encoder: {...}, load_torque}``;
        unknown keys raise :class:`ParameterError`."""
        groups = {"motor": MotorParams, "current_loop": CurrentLoopParams, "encoder": EncoderParams}
        known = {f"{key}.{f.name}" for key, kind in groups.items() for f in fields(kind)}
        given = {f"{key}.{name}" for key in groups for name in (values.get(key) or {})}
        unknown = (set(values) - set(groups) - {"load_torque"}) | (given - known)
        if unknown:
            raise ParameterError(f"{YAML_NODE}: {unknown_names(unknown, known | {'load_torque'})}")
        kwargs: dict[str, Any] = {key: kind(**(values.get(key) or {}))
                                  for key, kind in groups.items()}
        if "load_torque" in values:
            kwargs["load_torque"] = values["load_torque"]
        return cls(**kwargs)

    @classmethod
    def from_yaml(cls, path: str | Path) -> "PmsmConfig":
        """Read the ``simulator: ros__parameters:`` section of a ROS 2 parameter file."""
        return cls.from_mapping(node_section(path, YAML_NODE))
