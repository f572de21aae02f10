"""The offline experiments: Table 2, PTOS against the cascade, one move (pure, no rclpy).

Each is a function of frozen dataclasses returning frozen dataclasses; ``ptos offline``
only parses options into them and prints the result.

* :func:`table2_rows` -- the paper's Table 2 on the nominal double integrator (1): the 2 %
  settling time of PTOS without limit and with v_m = 100 rad/s beside the paper's, the
  time-optimal (TOC) time and the physical ±2 % limit
  (:func:`~ptos_servo.core.limits.band_entry_time`), one :class:`Table2Row` per target.
* :func:`compare_rows` -- PTOS and the cascaded P / PI with trapezoidal profile
  (:mod:`ptos_servo.core.baseline`) on the same plant, targets π…8π, without and with the
  load d = -0.2 A (T_L = 0.2 k_t), one :class:`CompareRow` each.
* :func:`single_move` -- one move from rest at 0 on a :class:`PlantSetup`, its
  :class:`~ptos_servo.core.metrics.MoveMetrics`.
* :func:`default_controller` -- the controller parameters the product pairs with a plant
  (the default parameter files of ``ptos run``; the PMSM's include its drive model).

The plant is built by :func:`ptos_sim.stepping.make_plant`, the simulator node's factory,
with the exact position (the paper's Simulink study) on the double integrator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from ptos_servo.core.baseline import CascadeParams
from ptos_servo.core.limits import band_entry_time, toc_time
from ptos_servo.core.metrics import MoveMetrics, move_metrics
from ptos_servo.core.paper import TABLE2_PTOS, TABLE2_PTOS_VM100, TABLE2_V_MAX
from ptos_servo.core.params import OBSERVER_VARIANTS, PtosParams
from ptos_servo.closedloop.simulate import simulate
from ptos_servo.errors import ParameterError
from ptos_servo.validation import check_range, spec_field, validate_fields
from ptos_sim.params import PmsmConfig
from ptos_sim.plant import Plant
from ptos_sim.stepping import PLANTS, SimulatorSettings, make_plant

#: Targets of Table 2 [multiples of π] (the paper gives no π row; ours is shown).
TABLE2_TARGETS: tuple[int, ...] = tuple(TABLE2_PTOS)
#: Targets of :func:`compare_rows` [multiples of π] (Fig. 9's π, 2π, 4π and Table 2's 8π).
COMPARE_TARGETS: tuple[int, ...] = (1, 2, 4, 8)
#: Load case of :func:`compare_rows`: d = -0.2 A opposing the move (Figs. 6-8), T_L = 0.2 k_t.
COMPARE_LOAD_CURRENT = 0.2
#: Simulated time of a Table 2 move [s] (the slowest, 16π at v_m = 100, settles in 0.535 s).
TABLE2_DURATION = 1.2


@dataclass(frozen=True)
class PlantSetup:
    """The simulated plant of an experiment, at rest at 0 (SI units).

    The motor (its b = k_t / J, current loops, encoder) is ``config``'s; the load torque the
    plant sees is T = config.load_torque + load_torque - disturbance k_t [N m] (on the
    double integrator the input disturbance d = -T / k_t [A]).
    """

    kind: str = spec_field("double_integrator", "plant: the double integrator (1) or the PMSM (22)",
                           choices=PLANTS)
    disturbance: float = spec_field(0.0, "constant input disturbance d of (1)", "A",
                                    low=-1e3, high=1e3)
    load_torque: float = spec_field(0.0, "constant load torque T_L", "N m", low=-1e3, high=1e3)
    config: PmsmConfig = field(default_factory=PmsmConfig)

    def __post_init__(self) -> None:
        validate_fields(self)

    @property
    def total_load(self) -> float:
        """The load torque the plant sees [N m] (class docstring)."""
        return self.config.load_torque + self.load_torque - self.disturbance * self.config.motor.k_t

    def with_load(self, extra_torque: float) -> PlantSetup:
        """The same plant with ``extra_torque`` [N m] more load."""
        return replace(self, load_torque=self.load_torque + extra_torque)

    def build(self) -> Plant:
        """A new plant at rest at 0, by the simulator node's factory."""
        config = replace(self.config, load_torque=self.total_load)
        plant, _ = make_plant(SimulatorSettings(plant=self.kind), config, exact_position=True)
        plant.reset()
        return plant


def default_controller(plant: str = "double_integrator", paper: bool = False) -> PtosParams:
    """The controller the product pairs with ``plant`` (one of ``PLANTS``): the parameters
    of the default files ``ptos run --plant PLANT`` gives the controller node
    (:func:`ptos_servo.workspace.default_configs`): the paper's config/ptos_paper.yaml, and
    facing the PMSM its drive model config/ptos_pmsm_drive.yaml (tau_i, kappa_i,
    encoder_resolution: without it the paper's controller exceeds v_max by 4-5 % on the
    PMSM). ``paper``: the paper's controller alone, whatever the plant."""
    from ptos_servo.workspace import default_configs

    if plant not in PLANTS:
        raise ParameterError(f"plant = {plant!r}: one of {', '.join(PLANTS)}")
    files = default_configs(None if paper else plant)
    if not files:
        raise ParameterError("the default parameter files (config/) are not found")
    return PtosParams.from_files(files)


def auto_duration(params: PtosParams, target: float) -> float:
    """Simulated time for a move to ``target`` [rad] to settle with margin [s]:
    3 × the ±2 % limit + 0.4 s."""
    return 3.0 * band_entry_time(target, params.b, params.u_max, params.v_max) + 0.4


def _simulate_move(params: PtosParams | CascadeParams, plant: Plant, target: float,
                   duration: float) -> MoveMetrics:
    """One move from the plant's state to ``target`` [rad] over ``duration`` [s]."""
    y0 = plant.encoder_position()
    trace = simulate(params, plant, target, duration)
    return move_metrics(trace.t, trace.y, target, y0=y0, v=trace.v, u=trace.u,
                        u_max=params.u_max, v_max=params.v_max)


def single_move(params: PtosParams, plant: PlantSetup, target: float,
                duration: float | None = None) -> MoveMetrics:
    """PTOS moving ``plant`` from rest at 0 to ``target`` [rad, finite, nonzero] over
    ``duration`` [s] (default :func:`auto_duration`); the move's metrics."""
    check_range("target", target)
    if target == 0.0:
        raise ParameterError(f"target = {target!r}: must be nonzero (a move needs a distance)")
    if duration is None:
        duration = auto_duration(params, target)
    check_range("duration", duration, 0.0, low_open=True)
    return _simulate_move(params, plant.build(), target, duration)


def _finite(value: float) -> float | None:
    """A settling time or ratio; None where it is not defined (did not settle)."""
    return value if math.isfinite(value) else None


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a / b


@dataclass(frozen=True)
class Table2Row:
    """One target of Table 2 [rad]; times [s] (None: not published / did not settle).

    ``ptos*`` are this package's, with the observer variant asked for; ``*_other_observer``
    with the other variant (None unless asked for).
    """

    target: float
    paper_ptos: float | None
    paper_ptos_vm100: float | None
    ptos: float | None
    ptos_vm100: float | None
    toc: float
    limit: float
    limit_vm100: float
    ptos_other_observer: float | None = None
    ptos_vm100_other_observer: float | None = None

    @property
    def ratio_ptos_limit(self) -> float | None:
        """Settling time / the ±2 % limit without speed limit."""
        return _ratio(self.ptos, self.limit)

    @property
    def ratio_ptos_vm100_limit(self) -> float | None:
        """Settling time / the ±2 % limit at v_m = 100 rad/s."""
        return _ratio(self.ptos_vm100, self.limit_vm100)

    def as_dict(self, other_observer: bool = False) -> dict[str, float | None]:
        """The row as the table prints it (keys in column order), ``*_other_observer`` too
        when ``other_observer``."""
        out: dict[str, float | None] = {
            "target": self.target, "paper_ptos": self.paper_ptos,
            "paper_ptos_vm100": self.paper_ptos_vm100, "ptos": self.ptos,
            "ptos_vm100": self.ptos_vm100, "toc": self.toc, "limit": self.limit,
            "limit_vm100": self.limit_vm100, "ratio_ptos_limit": self.ratio_ptos_limit,
            "ratio_ptos_vm100_limit": self.ratio_ptos_vm100_limit,
        }
        if other_observer:
            out["ptos_other_observer"] = self.ptos_other_observer
            out["ptos_vm100_other_observer"] = self.ptos_vm100_other_observer
        return out


def other_observer(observer: str) -> str:
    """The observer variant that is not ``observer`` (``zoh`` ↔ ``paper``)."""
    (other,) = (v for v in OBSERVER_VARIANTS if v != observer)
    return other


def table2_rows(observer: str = "zoh", compare_observers: bool = False,
                targets: tuple[int, ...] = TABLE2_TARGETS) -> list[Table2Row]:
    """Table 2 with the paper's controller (:class:`PtosParams` defaults) and ``observer``
    variant on the nominal double integrator, one row per target [multiples of π];
    ``compare_observers`` also runs the other variant."""
    base = PtosParams(observer=observer)
    nominal = PlantSetup()

    def settle(variant: str, v_max: float, theta: float) -> float | None:
        params = base.replace(v_max=v_max, observer=variant)
        return _finite(_simulate_move(params, nominal.build(), theta, TABLE2_DURATION).settling_time)

    other = other_observer(observer)
    rows = []
    for m in targets:
        theta = m * math.pi
        rows.append(Table2Row(
            target=theta,
            paper_ptos=TABLE2_PTOS.get(m),
            paper_ptos_vm100=TABLE2_PTOS_VM100.get(m),
            ptos=settle(observer, math.inf, theta),
            ptos_vm100=settle(observer, TABLE2_V_MAX, theta),
            toc=toc_time(theta, base.b, base.u_max),
            limit=band_entry_time(theta, base.b, base.u_max),
            limit_vm100=band_entry_time(theta, base.b, base.u_max, TABLE2_V_MAX),
            ptos_other_observer=settle(other, math.inf, theta) if compare_observers else None,
            ptos_vm100_other_observer=settle(other, TABLE2_V_MAX, theta) if compare_observers else None,
        ))
    return rows


def matched_cascade(ptos: PtosParams, omega_c: float | None = None,
                    alpha: float | None = None) -> CascadeParams:
    """The cascade PTOS is compared with: the same b, u_max, T and v_max, the profile's
    a_max = alpha b u_max (default PTOS's alpha), velocity-loop crossover ``omega_c``
    [rad/s] (default PTOS's omega_o), gains by :meth:`CascadeParams.tuned`."""
    return CascadeParams.tuned(
        ptos.omega_o if omega_c is None else omega_c,
        b=ptos.b, u_max=ptos.u_max, T=ptos.T, v_max=ptos.v_max,
        alpha=ptos.alpha if alpha is None else alpha,
    )


@dataclass(frozen=True)
class CompareRow:
    """PTOS and the cascade moving from rest to ``target`` [rad] under ``load_torque`` [N m]
    (added to the plant's): settling time [s] (None: did not settle), overshoot [%],
    steady-state error [rad]; ``limit`` is the ±2 % limit of the unloaded plant [s] (the
    loaded one accelerates at b (u_max - 0.2) and brakes at b (u_max + 0.2))."""

    target: float
    load_torque: float
    ptos_settling_time: float | None
    ptos_overshoot_percent: float
    ptos_steady_state_error: float
    cascade_settling_time: float | None
    cascade_overshoot_percent: float
    cascade_steady_state_error: float
    limit: float

    @property
    def ratio_cascade_ptos(self) -> float | None:
        """The cascade's settling time / PTOS's."""
        return _ratio(self.cascade_settling_time, self.ptos_settling_time)

    def as_dict(self) -> dict[str, Any]:
        """The row with its ratio (keys in this order)."""
        out: dict[str, Any] = {name: getattr(self, name) for name in self.__dataclass_fields__}
        out["ratio_cascade_ptos"] = self.ratio_cascade_ptos
        return out


def compare_rows(ptos: PtosParams, cascade: CascadeParams, plant: PlantSetup,
                 targets: tuple[int, ...] = COMPARE_TARGETS) -> list[CompareRow]:
    """PTOS against ``cascade`` (e.g. :func:`matched_cascade`) on ``plant``, per target
    [multiples of π], without and then with the load 0.2 k_t [N m] added (d = -0.2 A)."""
    k_t = plant.config.motor.k_t
    rows = []
    for extra in (0.0, COMPARE_LOAD_CURRENT * k_t):
        case = plant.with_load(extra)
        for m in targets:
            theta = m * math.pi
            duration = auto_duration(ptos, theta)
            p = _simulate_move(ptos, case.build(), theta, duration)
            c = _simulate_move(cascade, case.build(), theta, duration)
            rows.append(CompareRow(
                target=theta, load_torque=case.load_torque,
                ptos_settling_time=_finite(p.settling_time),
                ptos_overshoot_percent=p.overshoot_percent,
                ptos_steady_state_error=p.steady_state_error,
                cascade_settling_time=_finite(c.settling_time),
                cascade_overshoot_percent=c.overshoot_percent,
                cascade_steady_state_error=c.steady_state_error,
                limit=band_entry_time(theta, plant.config.motor.b, ptos.u_max, ptos.v_max),
            ))
    return rows
