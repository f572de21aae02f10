"""``ptos offline``: the controller on a simulated plant (double integrator or PMSM), no ROS.

* ``ptos offline table2 [--json] [--observer zoh|paper] [--compare-observers]``: the paper's
  Table 2 (settling times into the +-2 % band) beside ours, the TOC formula and the physical
  +-2 % limit.
* ``ptos offline step --target R [--plant pmsm] [--load-torque T_L] [...]``: one move from
  rest at 0 on the double integrator (default) or the PMSM with its current loops, its metrics.
* ``ptos offline compare [--plant pmsm] [--json] [...]``: PTOS against the cascaded P / PI
  baseline with trapezoidal profile (:mod:`ptos_servo.core.baseline`) on the same plant,
  targets pi..8pi, without and with the load d = -0.2 A (T_L = 0.2 k_t).

The plant of ``step`` and ``compare`` is built by :func:`build_plant` from the options that
:func:`add_plant_arguments` adds; other plants extend those two functions. The PTOS design
options of both are :func:`add_ptos_arguments`.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from ptos_servo.core.paper import TABLE2_PTOS as PAPER_PTOS
from ptos_servo.core.paper import TABLE2_PTOS_VM100 as PAPER_PTOS_VM100
from ptos_servo.core.paper import TABLE2_V_MAX

#: Targets of Table 2 [multiples of pi] (the paper gives no pi row; ours is shown).
TABLE2_TARGETS: tuple[int, ...] = tuple(PAPER_PTOS)

#: Targets of ``compare`` [multiples of pi] (Fig. 9's pi, 2pi, 4pi and Table 2's 8pi).
COMPARE_TARGETS: tuple[int, ...] = (1, 2, 4, 8)

#: Load case of ``compare``: d = -0.2 A opposing the move (Figs. 6-8), i.e. T_L = 0.2 k_t.
COMPARE_LOAD_CURRENT = 0.2


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("offline", help="simulate the controller on a plant, no ROS")
    sub = parser.add_subparsers(title="offline commands", metavar="WHAT", required=True)

    table = sub.add_parser("table2", help="reproduce the paper's Table 2 (settling times)")
    table.add_argument("--json", action="store_true", help="print one JSON object per target")
    table.add_argument("--observer", choices=("zoh", "paper"), default="zoh")
    table.add_argument(
        "--compare-observers", action="store_true",
        help="add columns with the other observer variant (keys *_other_observer)",
    )
    table.set_defaults(handler=run_table2)

    step = sub.add_parser("step", help="one move from rest; print its metrics")
    step.add_argument("--target", type=float, required=True, help="target position R [rad]")
    add_ptos_arguments(step)
    step.add_argument("--duration", type=float, default=None, help="simulated time [s] (default: automatic)")
    step.add_argument("--json", action="store_true")
    add_plant_arguments(step)
    step.set_defaults(handler=run_step)

    compare = sub.add_parser(
        "compare", help="PTOS against a cascaded P/PI with trapezoidal profile on the same plant",
    )
    add_ptos_arguments(compare)
    compare.add_argument(
        "--omega-c", type=float, default=None,
        help="the cascade's velocity-loop crossover [rad/s] (default: omega_o, the tuning rule)",
    )
    compare.add_argument(
        "--cascade-alpha", type=float, default=None,
        help="the cascade's profile acceleration a_max = alpha b u_max (default: PTOS's alpha)",
    )
    compare.add_argument("--json", action="store_true", help="print one JSON object per case")
    add_plant_arguments(compare)
    compare.set_defaults(handler=run_compare)


def add_ptos_arguments(parser: argparse.ArgumentParser) -> None:
    """The PTOS design options (PtosParams fields; --b and --v-max also set the cascade's)."""
    parser.add_argument("--v-max", type=float, default=math.inf, help="speed limit [rad/s] (default: none)")
    parser.add_argument("--zeta", type=float, default=None)
    parser.add_argument("--y-l", type=float, default=None, help="linear-zone half width [rad]")
    parser.add_argument("--alpha", type=float, default=None)
    parser.add_argument("--omega-o", type=float, default=None, help="observer pole radius [rad/s]")
    parser.add_argument("--b", type=float, default=None, help="the controller's b [rad/(s^2 A)] (plant: --b-plant)")
    parser.add_argument("--observer", choices=("zoh", "paper"), default=None)


def add_plant_arguments(parser: argparse.ArgumentParser) -> None:
    """Options describing the simulated plant of ``step``."""
    parser.add_argument(
        "--plant", choices=("double-integrator", "pmsm"), default="double-integrator",
        help="the paper's double integrator (1) or the PMSM (22) with its 20 kHz current loops",
    )
    parser.add_argument("--disturbance", type=float, default=0.0, help="constant input disturbance d [A]")
    parser.add_argument(
        "--load-torque", type=float, default=0.0,
        help="constant load torque T_L [N m]; on the double integrator d = -T_L / k_t",
    )
    parser.add_argument(
        "--b-plant", type=float, default=None,
        help="the plant's b [rad/(s^2 A)] (default: the paper's 1120, whatever the controller's --b)",
    )
    parser.add_argument(
        "--pmsm-config", default=None,
        help="ROS parameter file with a 'simulator' section for --plant pmsm (default: the rig)",
    )


def build_plant(args: argparse.Namespace, params: Any) -> Any:
    """The plant of ``step``, at rest at 0. The double integrator saturates at the
    controller's u_max; on the PMSM, a --disturbance d [A] adds the load torque -d k_t."""
    from dataclasses import replace

    from ptos_servo.core.params import PtosParams
    from ptos_sim.double_integrator import DoubleIntegrator
    from ptos_sim.params import PmsmConfig
    from ptos_sim.pmsm import PmsmPlant

    b_plant = PtosParams().b if args.b_plant is None else args.b_plant
    config = PmsmConfig() if args.pmsm_config is None else PmsmConfig.from_yaml(args.pmsm_config)
    if args.plant == "pmsm":
        if args.b_plant is not None:
            config = replace(config, motor=replace(config.motor, b=b_plant))
        load = config.load_torque + args.load_torque - args.disturbance * config.motor.k_t
        plant: Any = PmsmPlant(config, load=load)
    else:
        d = args.disturbance - args.load_torque / config.motor.k_t
        plant = DoubleIntegrator(b=b_plant, disturbance=d, u_max=params.u_max)
    plant.reset()
    return plant


def _params_from_args(args: argparse.Namespace) -> Any:
    from ptos_servo.core.params import PtosParams

    names = ("zeta", "y_l", "alpha", "omega_o", "b", "observer")  # PtosParams fields == option dests
    changes = {name: getattr(args, name) for name in names if getattr(args, name) is not None}
    return PtosParams().replace(v_max=args.v_max, **changes)


def simulate_move(params: Any, plant: Any, target: float, duration: float) -> Any:
    """Simulate one move from the plant's state to ``target``; return its MoveMetrics."""
    from ptos_servo.core.metrics import move_metrics
    from ptos_servo.core.simulate import simulate

    y0 = plant.encoder_position()
    trace = simulate(params, plant, target, duration)
    return move_metrics(
        trace.t, trace.y, target, y0=y0, v=trace.v, u=trace.u, u_max=params.u_max, v_max=params.v_max
    )


def _auto_duration(params: Any, target: float) -> float:
    from ptos_servo.core.limits import band_entry_time

    return 3.0 * band_entry_time(target, params.b, params.u_max, params.v_max) + 0.4


def run_step(args: argparse.Namespace) -> int:
    from ptos_servo.errors import UserError

    if args.target == 0.0 or not math.isfinite(args.target):
        raise UserError(f"--target {args.target} must be finite and nonzero")
    params = _params_from_args(args)
    plant = build_plant(args, params)
    duration = args.duration if args.duration is not None else _auto_duration(params, args.target)
    metrics = simulate_move(params, plant, args.target, duration)
    result = metrics.as_dict()
    if args.json:
        print(json.dumps(result))
    else:
        units = {"target": "rad", "y0": "rad", "settling_time": "s", "overshoot_percent": "%",
                 "steady_state_error": "rad", "rise_time": "s", "peak_speed": "rad/s",
                 "speed_excess_percent": "%", "saturated_fraction": ""}
        for key, value in result.items():
            text = "n/a" if value is None else f"{value:.6g}"
            print(f"{key:22s} {text} {units[key]}".rstrip())
    return 0


def table2_rows(observer: str = "zoh", compare: bool = False) -> list[dict[str, float | None]]:
    """One dict per Table 2 target: the paper's values, ours, TOC and the +-2 % limit [s]."""
    from ptos_servo.core.limits import band_entry_time, toc_time
    from ptos_servo.core.params import PtosParams
    from ptos_sim.double_integrator import DoubleIntegrator

    def settle(variant: str, v_max: float, theta: float) -> float | None:
        params = PtosParams(v_max=v_max, observer=variant)
        plant = DoubleIntegrator(b=params.b, u_max=params.u_max)
        plant.reset()
        value = simulate_move(params, plant, theta, 1.2).settling_time
        return None if math.isnan(value) else value

    base = PtosParams()
    other = "paper" if observer == "zoh" else "zoh"
    rows = []
    for m in TABLE2_TARGETS:
        theta = m * math.pi
        row: dict[str, float | None] = {
            "target": theta,
            "paper_ptos": PAPER_PTOS[m],
            "paper_ptos_vm100": PAPER_PTOS_VM100[m],
            "ptos": settle(observer, math.inf, theta),
            "ptos_vm100": settle(observer, TABLE2_V_MAX, theta),
            "toc": toc_time(theta, base.b, base.u_max),
            "limit": band_entry_time(theta, base.b, base.u_max),
            "limit_vm100": band_entry_time(theta, base.b, base.u_max, TABLE2_V_MAX),
        }
        row["ratio_ptos_limit"] = _ratio(row["ptos"], row["limit"])
        row["ratio_ptos_vm100_limit"] = _ratio(row["ptos_vm100"], row["limit_vm100"])
        if compare:
            row["ptos_other_observer"] = settle(other, math.inf, theta)
            row["ptos_vm100_other_observer"] = settle(other, TABLE2_V_MAX, theta)
        rows.append(row)
    return rows


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a / b


def run_table2(args: argparse.Namespace) -> int:
    rows = table2_rows(args.observer, args.compare_observers)
    if args.json:
        for row in rows:
            print(json.dumps({"observer": args.observer, **row}))
        return 0
    columns = [k for k in rows[0] if k != "target"]
    other = "paper" if args.observer == "zoh" else "zoh"
    print(f"Table 2: settling time [s] into +-2 % (observer {args.observer!r}"
          + (f", *_other_observer: {other!r})" if args.compare_observers else ")"))
    print(f"{'target':>8s} " + " ".join(f"{c:>{max(10, len(c))}s}" for c in columns))
    for row in rows:
        cells = []
        for c in columns:
            v = row[c]
            cells.append(f"{'-' if v is None else f'{v:.4f}':>{max(10, len(c))}s}")
        print(f"{row['target'] / math.pi:6.0f}pi " + " ".join(cells))  # type: ignore[operator]
    return 0


def compare_rows(args: argparse.Namespace) -> list[dict[str, float | None]]:
    """PTOS and the cascade on the plant of ``args``, per target and load: one dict each.

    Both controllers get the same b, u_max, alpha (unless --cascade-alpha), T and v_max (the
    cascade's gains by :meth:`CascadeParams.tuned`); the load case adds T_L = 0.2 k_t (d = -0.2 A) to the plant.
    Times in s, overshoot in %, errors in rad; ``limit`` is the +-2 % limit of the unloaded
    plant (the loaded one accelerates at b (u_max - 0.2) and brakes at b (u_max + 0.2)).
    """
    from ptos_servo.analysis.moves import finite_or_none
    from ptos_servo.core.baseline import CascadeParams
    from ptos_servo.core.limits import band_entry_time
    from ptos_sim.params import PmsmConfig

    ptos = _params_from_args(args)
    cascade = CascadeParams.tuned(
        ptos.omega_o if args.omega_c is None else args.omega_c,
        b=ptos.b, u_max=ptos.u_max, T=ptos.T, v_max=ptos.v_max,
        alpha=ptos.alpha if args.cascade_alpha is None else args.cascade_alpha,
    )
    k_t = (PmsmConfig() if args.pmsm_config is None else PmsmConfig.from_yaml(args.pmsm_config)).motor.k_t
    b_plant = type(ptos)().b if args.b_plant is None else args.b_plant  # as build_plant
    rows = []
    for load in (0.0, COMPARE_LOAD_CURRENT * k_t):
        case = argparse.Namespace(**{**vars(args), "load_torque": args.load_torque + load})
        for m in COMPARE_TARGETS:
            theta = m * math.pi
            duration = _auto_duration(ptos, theta)
            row: dict[str, float | None] = {"target": theta, "load_torque": case.load_torque}
            for name, params in (("ptos", ptos), ("cascade", cascade)):
                metrics = simulate_move(params, build_plant(case, ptos), theta, duration)
                row[f"{name}_settling_time"] = finite_or_none(metrics.settling_time)
                row[f"{name}_overshoot_percent"] = metrics.overshoot_percent
                row[f"{name}_steady_state_error"] = metrics.steady_state_error
            row["limit"] = band_entry_time(theta, b_plant, ptos.u_max, ptos.v_max)
            row["ratio_cascade_ptos"] = _ratio(row["cascade_settling_time"], row["ptos_settling_time"])
            rows.append(row)
    return rows


def run_compare(args: argparse.Namespace) -> int:
    rows = compare_rows(args)
    if args.json:
        for row in rows:
            print(json.dumps({"plant": args.plant, **row}))
        return 0
    print(f"PTOS vs cascaded P/PI with trapezoidal profile on the {args.plant}: settling time [s] into"
          " +-2 %, overshoot [%], steady-state error [rad] (max |e| over the last 50 ms)")
    header = ("target", "T_L[Nm]", "ptos_ts", "ptos_os%", "ptos_ess", "casc_ts", "casc_os%", "casc_ess",
              "limit", "casc/ptos")
    print(" ".join(f"{h:>9s}" for h in header))
    for row in rows:
        cells = [f"{row['target'] / math.pi:7.0f}pi",  # type: ignore[operator]
                 f"{row['load_torque']:9.4f}"]
        for name in ("ptos", "cascade"):
            ts = row[f"{name}_settling_time"]
            cells += [f"{'-' if ts is None else f'{ts:.4f}':>9s}", f"{row[f'{name}_overshoot_percent']:9.2f}",
                      f"{row[f'{name}_steady_state_error']:9.2e}"]
        ratio = row["ratio_cascade_ptos"]
        cells += [f"{row['limit']:9.4f}", f"{'-' if ratio is None else f'{ratio:.3f}':>9s}"]
        print(" ".join(cells))
    return 0
