"""Design parameters of the robust PTOS controller and the gains derived from them.

Gains per (5)-(6) and (8) of Cheng & Hu (2014), speed-constraint distances per (19)-(20);
see the equations sheet. SI units: rad, rad/s, A, s; ``b`` in rad/(s^2 A).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Iterable, Mapping

from ptos_servo.core.sampled import MAX_DELAY_PERIODS, delay_split, quantization_margin
from ptos_servo.errors import ParameterError
from ptos_servo.paramfile import (load_parameter_file, merge_parameters, node_parameters,
                                  node_section, unknown_names)
from ptos_servo.validation import check_range, spec_field, validate_fields

#: Observer variants: ``"zoh"`` is designed on the exact zero-order-hold model of the sampled
#: plant; ``"paper"`` is the continuous reduced-order observer (10)/(23) discretised.
OBSERVER_VARIANTS: tuple[str, ...] = ("zoh", "paper")

#: Sample timing the observer models: ``"nominal"`` (every interval T, every command acting
#: input_delay after its sample) or ``"measured"`` (each interval from the sample stamps and
#: each command's delay from the controller's own timing, see :mod:`ptos_servo.core.observer`).
SAMPLE_TIMINGS: tuple[str, ...] = ("nominal", "measured")

#: Largest observer bandwidth relative to the sampling rate: omega_o <= 2*pi / (10 T), i.e. the
#: observer poles at most a tenth of the sampling frequency, the usual bound for a sampled
#: design to behave like its continuous counterpart (at T = 2 ms: omega_o <= 314 rad/s).
OMEGA_O_SAMPLING_FRACTION = 0.1

#: Shortest controller sample period [s] (100 kHz, far beyond what a Python node can run).
T_MIN = 1e-5

#: Static upper bound of omega_o [rad/s]: the derived bound 2*pi/(10 T) at T = T_MIN
#: (about 6.28e4); the bound at the actual T is checked in ``__post_init__``.
OMEGA_O_HIGH = OMEGA_O_SAMPLING_FRACTION * 2.0 * math.pi / T_MIN

#: Largest drive current limit accepted [A] (and so the largest u_max).
CURRENT_LIMIT_HIGH = 100.0

#: Peak current of the paper's motor 60CB020C [A]: not in the paper, ASSUMED 3 x the rated
#: current (rated torque / k_t = 0.64 N m / 0.712 N m/A = 0.9 A), as is usual for AC servo
#: drives. The default drive current limit of the controller (and of the simulated drive).
PAPER_PEAK_CURRENT = 2.7

#: Node name of the controller's section in a ROS-style parameter file.
YAML_NODE = "controller"


@dataclass(frozen=True)
class PtosParams:
    """Robust PTOS design (Section 5 of the paper: the rig's values are the defaults).

    Each field is defined once (description with its equation, unit, range) with
    :func:`~ptos_servo.validation.spec_field`; ``__post_init__`` checks those ranges, then
    the derived bounds: omega_o <= 2 pi / (10 T) and u_max <= current_limit.

    Attributes:
        b: plant gain of (1), rad/(s^2 A) (b = k_t / J).
        u_max: actuator saturation of (2), A; at most ``current_limit``.
        zeta: damping of the PTOS linear zone, (6).
        y_l: half width of the linear zone, rad, (4).
        alpha: acceleration discount factor in (0, 1), (4).
        T: controller sample period, s.
        omega_o: observer pole radius (Butterworth pair), rad/s, (23).
        v_max: speed constraint v_m, rad/s; ``math.inf`` disables speed regulation, (19)-(21).
        k_p: speed-regulation gain of (21), A s/rad.
        observer: ``"zoh"`` or ``"paper"``, see :mod:`ptos_servo.core.observer`.
        current_limit: the drive's current limit, A (read-only). It lives here because it
            bounds the law's saturation u_max of (2): a u_max the drive cannot deliver would
            make the controller's model of its own output wrong. The default is the paper
            motor's peak current, ASSUMED 3 x rated (0.64 N m / 0.712 N m/A = 0.9 A) = 2.7 A.
        input_delay: time from the sample to the command taking effect that the observer, the
            law and the speed prediction model, s, 0 <= input_delay <= 2 T (0: at the sample;
            T: a synchronous fieldbus command, acting at the next SYNC). Its whole periods m
            are predicted (the law acts on the state when its command will act, from the
            commands in flight), its fraction is the split-sample model
            (:mod:`ptos_servo.core.observer`). A delay of T or more needs the nominal timing
            and kappa_i = 0; tau_i > 0 needs a whole number of periods (0, T, 2 T).
        tau_i: time constant of the drive's current loop, s, modelled as a first-order lag
            i' = (u - i) / tau_i of the current i behind its reference u (0: no lag, the
            paper's model). The observer and the speed stage (21) use it (see
            :mod:`ptos_servo.core.controller`). For the simulated paper's drive
            (config/ptos_pmsm_drive.yaml, with config/pmsm_60cb020c.yaml) it is the area of the
            normalised i_q step response's deficit, tau_i = int_0^inf (1 - i_q(t)/i_q(inf)) dt,
            with the rotor locked (``PmsmPlant(speed_held=True)``, Table 1's gains at 20 kHz):
            1.5 ms (computed by test_core_current_lag.py). That area is the equivalent
            first-order time constant: the speed still to come after a step of the command is
            b times it.
        kappa_i: current deficit of the drive's current loop per unit acceleration,
            A s^2/rad: a PI current loop without back-EMF feed-forward follows its reference
            with i = i* - kappa_i omega_r' (its integral must ramp with the back-EMF
            p psi omega_r), so the drive's gain is b / (1 + kappa_i b) while it accelerates
            and b at constant speed (0: none, the paper's model). The speed stage (21) uses
            it (see :mod:`ptos_servo.core.controller`). For a surface PMSM with a per-sample
            integral gain k_i at f_s: kappa_i = p psi / (k_i f_s) = k_t / (1.5 k_i f_s); the
            simulated paper's drive (config/ptos_pmsm_drive.yaml): 0.712 / (1.5 x 0.1905 x
            20000) = 1.2458e-4 (kappa_i b = 0.1395), published values only.
        sample_timing: ``"nominal"`` or ``"measured"``: with ``"measured"`` (ZOH observer) the
            observer takes each interval between samples from their stamps and the command as
            it acted over it, each from its publication (the controller's measured latency
            after its sample) plus ``input_delay`` (which then is the delivery beyond the
            publication; allowed with tau_i too), and the law acts on the state predicted to
            when its command will act (the median of the last delays). Needs the encoder's
            stamps on the controller's clock (one machine, or synchronised clocks). Lockstep
            is unchanged bit for bit (intervals T, latency 0).
        encoder_resolution: the resolution q of the drive's position encoder that the speed
            stage allows for, rad (2 pi / counts per revolution; 0: exact position, the
            paper's simulation): (21) regulates to v_max - Delta_q, Delta_q the worst-case
            speed excursion q/2 of quantisation can cause in the speed loop
            (:attr:`quantization_margin`); v_max must exceed
            2 Delta_q.
    """

    b: float = spec_field(1120.0, "plant gain b = k_t / J of (1)", "rad/(s^2 A)",
                          low=0.0, high=1e6, low_open=True)
    u_max: float = spec_field(1.5, "actuator limit u_max of (2): i_q saturation; "
                              "at most current_limit", "A",
                              low=0.0, high=CURRENT_LIMIT_HIGH, low_open=True)
    zeta: float = spec_field(0.8, "damping zeta of the PTOS linear zone, (6)", "",
                             low=0.0, high=10.0, low_open=True)
    y_l: float = spec_field(1.2, "half width y_l of the PTOS linear zone, (4)", "rad",
                            low=0.0, high=100.0, low_open=True)
    alpha: float = spec_field(0.95, "acceleration discount factor alpha of (4)", "",
                              low=0.0, high=1.0, low_open=True, high_open=True)
    T: float = spec_field(0.002, "controller sample period T", "s",
                          low=T_MIN, high=1.0, read_only=True)
    omega_o: float = spec_field(110.0, "observer pole radius omega_o (Butterworth pair) of "
                                "(23); at most 2 pi / (10 T)", "rad/s",
                                low=0.0, high=OMEGA_O_HIGH, low_open=True)
    v_max: float = spec_field(math.inf, "speed constraint v_m of (19)-(21); "
                              ".inf disables speed regulation", "rad/s",
                              low=0.0, high=math.inf, low_open=True, allow_inf=True)
    k_p: float = spec_field(0.1, "speed-regulation gain k_p of (21)", "A s/rad",
                            low=0.0, high=100.0, low_open=True)
    observer: str = spec_field("zoh", "observer discretisation: zoh (exact ZOH model of the "
                               "sampled plant) or paper ((10)/(23) discretised)",
                               choices=OBSERVER_VARIANTS)
    current_limit: float = spec_field(
        PAPER_PEAK_CURRENT, "drive current limit (the motor's peak current, ASSUMED 3 x rated "
        "0.9 A); bounds u_max", "A", low=0.0, high=CURRENT_LIMIT_HIGH, low_open=True,
        read_only=True)
    input_delay: float = spec_field(
        0.0, "input delay tau modelled by the observer, the law and the speed prediction: the "
        "command acts tau after its sample (exact discretisation; whole periods predicted from "
        "the commands in flight); 0 <= tau <= 2 T (T: a synchronous fieldbus command)", "s",
        low=0.0, high=1.0)
    tau_i: float = spec_field(
        0.0, "time constant tau_i of the drive's current loop, modelled as a first-order lag "
        "by the observer and the speed stage (21) (0: no lag, the paper's model)", "s",
        low=0.0, high=1.0)
    kappa_i: float = spec_field(
        0.0, "current deficit of the drive's current loop per unit acceleration, i = i* - "
        "kappa_i omega_r' (PI loop without back-EMF feed-forward: p psi / (k_i f_s)), used by "
        "the speed stage (21) (0: none, the paper's model)", "A s^2/rad", low=0.0, high=1.0)
    encoder_resolution: float = spec_field(
        0.0, "resolution of the drive's encoder (2 pi / counts per rev) the speed stage (21) "
        "allows for: it regulates to v_max minus the worst-case speed ripple of quantisation "
        "(0: exact position)", "rad", low=0.0, high=1.0)

    sample_timing: str = spec_field(
        "nominal", "sample timing the observer and the law model: nominal (intervals T, each "
        "command acting input_delay after its sample) or measured (intervals from the stamps, "
        "each command acting from its publication + input_delay, the law on the state "
        "predicted to then; zoh observer)", choices=SAMPLE_TIMINGS)

    def __post_init__(self) -> None:
        validate_fields(self)
        omega_o_max = OMEGA_O_SAMPLING_FRACTION * 2.0 * math.pi / self.T
        try:
            check_range("omega_o", self.omega_o, 0.0, omega_o_max, low_open=True)
        except ParameterError as exc:
            raise ParameterError(f"{exc} (at most a tenth of the sampling rate: "
                                 f"2 pi / (10 T) for T = {self.T} s)") from None
        if self.u_max > self.current_limit:
            raise ParameterError(
                f"u_max = {self.u_max!r}: allowed range is (0, current_limit = "
                f"{self.current_limit!r}] (the drive's current limit)")
        check_range("input_delay", self.input_delay, 0.0, MAX_DELAY_PERIODS * self.T)
        if self.input_delay >= self.T and self.sample_timing == "measured":
            raise ParameterError("input_delay >= T needs sample_timing = 'nominal' (with the "
                                 "measured timing input_delay is the delivery beyond the "
                                 "publication, less than T)")
        if self.input_delay >= self.T and self.kappa_i > 0.0:
            raise ParameterError("input_delay >= T needs kappa_i = 0 (the current-deficit model "
                                 "takes each command acting within its sample)")
        if self.input_delay > 0.0 and self.observer != "zoh":
            raise ParameterError("input_delay > 0 needs observer = 'zoh' (the paper's variant "
                                 "has no delay model)")
        if self.sample_timing == "measured" and self.observer != "zoh":
            raise ParameterError("sample_timing = 'measured' needs observer = 'zoh' (the "
                                 "paper's variant has no timing model)")
        if self.encoder_resolution > 0.0 and self.speed_limited:
            margin = self.quantization_margin
            if self.v_max <= 2.0 * margin:
                raise ParameterError(
                    f"v_max = {self.v_max!r}: with encoder_resolution = {self.encoder_resolution!r} "
                    f"it must exceed 2 x the quantisation margin {margin:.4g} rad/s")
        fraction = delay_split(self.T, self.input_delay)[1]
        if self.tau_i > 0.0 and (self.observer != "zoh" or (
                fraction > 0.0 and self.sample_timing != "measured")):
            raise ParameterError("tau_i > 0 needs observer = 'zoh', and input_delay a whole "
                                 "number of periods (0, T, 2 T) unless sample_timing = "
                                 "'measured' (the nominal current-lag model extends the ZOH "
                                 "observer with each command acting over whole samples; add "
                                 "a fraction of a period to tau_i instead, a delay adds its "
                                 "length to the current step response's deficit area that "
                                 "tau_i models, or measure the timing)")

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

    @property
    def quantization_margin(self) -> float:
        """Delta_q [rad/s]: the worst-case excursion of the true speed that the encoder's
        quantisation causes in the speed loop (21) (:func:`ptos_servo.core.sampled.quantization_margin`;
        0 with an exact encoder or without a speed limit)."""
        if self.encoder_resolution <= 0.0 or not self.speed_limited:
            return 0.0
        return quantization_margin(self.encoder_resolution, self.k_p, self.observer, self.b,
                                   self.T, self.omega_o, self.input_delay)

    # --- construction -----------------------------------------------------------------
    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "PtosParams":
        """Build from a flat mapping of field names; unknown keys raise ParameterError.

        ``v_max`` may be given as ``null``/``None``, ``inf`` or ``".inf"`` to disable the limit.
        """
        known = {f.name for f in fields(cls)}
        unknown = set(values) - known
        if unknown:
            raise ParameterError(f"controller: {unknown_names(unknown, known)}")
        kwargs = dict(values)
        if "v_max" in kwargs and (kwargs["v_max"] is None or kwargs["v_max"] in ("inf", ".inf")):
            kwargs["v_max"] = math.inf
        return cls(**kwargs)

    @classmethod
    def from_yaml(cls, path: str | Path) -> "PtosParams":
        """Read the ``controller: ros__parameters:`` section of a ROS-style parameter file."""
        return cls.from_mapping(node_section(path, YAML_NODE))

    @classmethod
    def from_files(cls, paths: Iterable[str | Path]) -> "PtosParams":
        """The controller a node started with ``--config`` ``paths`` (in order) gets: the
        ``controller`` sections of the files merged as rcl merges them
        (:func:`~ptos_servo.paramfile.merge_parameters`: a later value wins), over the
        defaults; files without a controller section (the simulator's) add nothing.

        Raises:
            ParameterError: a file unreadable or malformed, or an unknown or invalid value.
        """
        merged: dict[str, Any] = {}
        for path in paths:
            merge_parameters(merged, node_parameters(load_parameter_file(path), YAML_NODE) or {})
        return cls.from_mapping(merged)

    def replace(self, **changes: Any) -> "PtosParams":
        """A validated copy with some fields changed."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values.update(changes)
        return type(self).from_mapping(values)
