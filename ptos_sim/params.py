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
from ptos_servo.validation import check_range

#: The ROS node name whose ``ros__parameters`` section :meth:`PmsmConfig.from_yaml` reads.
YAML_NODE = "simulator"


@dataclass(frozen=True)
class MotorParams:
    """The surface-mounted PMSM of (22) with the rig's constants (Section 5).

    θ̇_r = ω_r,  ω̇_r = (k_t i_q − k_b ω_r − T_f − T_L)/J,
    i̇_q = (U_q − R_s i_q − ω L_d i_d − ω ψ)/L_q,  i̇_d = (U_d − R_s i_d + ω L_q i_q)/L_d,
    ω = p ω_r. The torque k_t i_q (no reluctance term) is exact for L_d = L_q (default).
    """

    pole_pairs: int = 4
    #: torque constant k_t [N·m/A]
    k_t: float = 0.712
    #: plant gain b = k_t / J of (1) [rad/s² per A], identified as 1120 on the rig
    b: float = 1120.0
    #: stator resistance per phase R_s [Ω] (assumed; not given in the paper)
    R_s: float = 5.8
    #: d- and q-axis inductances [H] (assumed; not given in the paper)
    L_d: float = 0.011
    L_q: float = 0.011
    #: viscous friction k_b [N·m·s/rad] (the paper takes 0)
    k_b: float = 0.0
    #: Coulomb friction magnitude T_c [N·m] (default 0)
    coulomb: float = 0.0
    #: DC-bus voltage V_dc [V] (assumed: rectified 220 V mains)
    v_dc: float = 311.0

    def __post_init__(self) -> None:
        check_range("pole_pairs", self.pole_pairs, 1, 100, integer=True)
        check_range("k_t", self.k_t, 0.0, 100.0, low_open=True)
        check_range("b", self.b, 0.0, 1e7, low_open=True)
        check_range("R_s", self.R_s, 0.0, 1e3, low_open=True)
        check_range("L_d", self.L_d, 0.0, 10.0, low_open=True)
        check_range("L_q", self.L_q, 0.0, 10.0, low_open=True)
        check_range("k_b", self.k_b, 0.0, 100.0)
        check_range("coulomb", self.coulomb, 0.0, 100.0)
        check_range("v_dc", self.v_dc, 0.0, 1e5, low_open=True)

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


@dataclass(frozen=True)
class CurrentLoopParams:
    """Discrete PID current loops at f_s (Table 1), in V/A per sample.

    u_k = k_p e_k + k_i Σ_{j≤k} e_j + k_d (e_k − e_{k−1}) for each axis (see
    :mod:`ptos_sim.current_loop` for why Table 1's k_i, k_d are per-sample gains).
    """

    kp_q: float = 19.053
    ki_q: float = 0.1905
    kd_q: float = 18.1
    kp_d: float = 43.301
    ki_d: float = 0.1443
    kd_d: float = 0.0
    #: sampling and PWM frequency [Hz]
    f_s: float = 20000.0
    #: conditional integration while the inverter limits the voltage vector
    anti_windup: bool = True
    #: feed-forward dq decoupling (off in the paper)
    decoupling: bool = False

    def __post_init__(self) -> None:
        for name in ("kp_q", "ki_q", "kd_q", "kp_d", "ki_d", "kd_d"):
            check_range(name, getattr(self, name), 0.0, 1e4)
        check_range("f_s", self.f_s, 100.0, 1e6)
        for name in ("anti_windup", "decoupling"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"{name} = {getattr(self, name)!r}: must be true or false")

    @property
    def period(self) -> float:
        """Current-loop sample period T_s = 1/f_s [s] (50 µs by default)."""
        return 1.0 / self.f_s


@dataclass(frozen=True)
class EncoderParams:
    """Incremental encoder: 2500 lines × 4 (quadrature) = 10 000 counts/rev by default."""

    counts_per_rev: int = 10000
    #: standard deviation of additive Gaussian angle noise before quantisation [rad]
    noise_std: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        check_range("counts_per_rev", self.counts_per_rev, 1, 2**31, integer=True)
        check_range("noise_std", self.noise_std, 0.0, 1.0)
        check_range("seed", self.seed, 0, 2**63, integer=True)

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
    #: constant load torque T_L [N·m]
    load_torque: float = 0.0

    def __post_init__(self) -> None:
        check_range("load_torque", self.load_torque, -1e3, 1e3)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "PmsmConfig":
        """Build from ``{motor: {...}, current_loop: {...}, encoder: {...}, load_torque}``;
        unknown keys raise :class:`ParameterError`."""
        groups = {"motor": MotorParams, "current_loop": CurrentLoopParams, "encoder": EncoderParams}
        unknown = set(values) - set(groups) - {"load_torque"}
        if unknown:
            raise ParameterError(f"unknown simulator parameter(s): {sorted(unknown)}")
        kwargs: dict[str, Any] = {}
        for key, kind in groups.items():
            sub = values.get(key, {}) or {}
            allowed = {f.name for f in fields(kind)}
            bad = set(sub) - allowed
            if bad:
                raise ParameterError(f"unknown {key} parameter(s): {sorted(bad)}")
            kwargs[key] = kind(**sub)
        if "load_torque" in values:
            kwargs["load_torque"] = values["load_torque"]
        return cls(**kwargs)

    @classmethod
    def from_yaml(cls, path: str | Path) -> "PmsmConfig":
        """Read the ``simulator: ros__parameters:`` section of a ROS 2 parameter file."""
        import yaml

        try:
            data = yaml.safe_load(Path(path).read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise ParameterError(f"cannot read simulator parameters from {path}: {exc}") from exc
        try:
            section = data[YAML_NODE]["ros__parameters"]
        except (TypeError, KeyError) as exc:
            raise ParameterError(
                f"{path}: no '{YAML_NODE}: ros__parameters:' section"
            ) from exc
        return cls.from_mapping(section)
