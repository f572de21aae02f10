"""``ptos offline``: the controller on a simulated plant (double integrator or PMSM), no ROS.

* ``ptos offline table2 [--json] [--observer zoh|paper] [--compare-observers]``: the paper's
  Table 2 (settling times into the +-2 % band) beside ours, the TOC formula and the physical
  +-2 % limit.
* ``ptos offline step --target R [--plant pmsm] [--load-torque T_L] [...]``: one move from
  rest at 0 on the double integrator (default) or the PMSM with its current loops, its metrics.
* ``ptos offline compare [--plant pmsm] [--json] [...]``: PTOS against the cascaded P / PI
  baseline with trapezoidal profile (:mod:`ptos_servo.core.baseline`) on the same plant,
  targets pi..8pi, without and with the load d = -0.2 A (T_L = 0.2 k_t).

The controller is the one ``ptos run`` pairs with the plant: the paper's on the double
integrator; on the PMSM the paper's with the drive model config/ptos_pmsm_drive.yaml (its
current loop's lag and deficit, the encoder's resolution), so that every v_max is kept;
``--paper-controller`` gives the paper's controller alone there too.

The experiments are :mod:`ptos_servo.closedloop.experiments`'; this module parses the options
into its dataclasses (:func:`plant_setup` from :func:`add_plant_arguments`'s options,
:func:`ptos_params` from :func:`add_ptos_arguments`') and prints the results.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from ptos_servo.cli.arguments import PLANT_CHOICES, plant_argument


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
    parser.add_argument(
        "--paper-controller", action="store_true",
        help="the paper's controller alone (config/ptos_paper.yaml) also on --plant pmsm, "
             "without the drive model config/ptos_pmsm_drive.yaml the PMSM's default includes",
    )


def add_plant_arguments(parser: argparse.ArgumentParser) -> None:
    """Options describing the simulated plant of ``step``."""
    parser.add_argument(
        "--plant", type=plant_argument, choices=PLANT_CHOICES, default="double_integrator",
        help="the paper's double integrator (1) or the PMSM (22) with its 20 kHz current loops "
             "(double-integrator is accepted too)",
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


def plant_setup(args: argparse.Namespace) -> Any:
    """The :class:`~ptos_servo.closedloop.experiments.PlantSetup` the plant options describe."""
    from dataclasses import replace

    from ptos_servo.closedloop.experiments import PlantSetup
    from ptos_sim.params import PmsmConfig

    config = PmsmConfig() if args.pmsm_config is None else PmsmConfig.from_yaml(args.pmsm_config)
    if args.b_plant is not None:
        config = replace(config, motor=replace(config.motor, b=args.b_plant))
    return PlantSetup(kind=args.plant, disturbance=args.disturbance,
                      load_torque=args.load_torque, config=config)


def ptos_params(args: argparse.Namespace) -> Any:
    """The :class:`~ptos_servo.core.params.PtosParams` the PTOS options describe, over the
    controller the product pairs with ``--plant``
    (:func:`~ptos_servo.closedloop.experiments.default_controller`: on the PMSM with its drive
    model, unless ``--paper-controller``)."""
    from ptos_servo.closedloop.experiments import default_controller

    names = ("zeta", "y_l", "alpha", "omega_o", "b", "observer")  # PtosParams fields == option dests
    changes = {name: getattr(args, name) for name in names if getattr(args, name) is not None}
    base = default_controller(args.plant, paper=args.paper_controller)
    return base.replace(v_max=args.v_max, **changes)


def run_step(args: argparse.Namespace) -> int:
    from ptos_servo.closedloop.experiments import single_move

    metrics = single_move(ptos_params(args), plant_setup(args), args.target, args.duration)
    result = metrics.as_dict()
    if args.json:
        print(json.dumps(result))
        return 0
    units = {"target": "rad", "y0": "rad", "settling_time": "s", "overshoot_percent": "%",
             "steady_state_error": "rad", "rise_time": "s", "peak_speed": "rad/s",
             "speed_excess_percent": "%", "saturated_fraction": ""}
    for key, value in result.items():
        text = "n/a" if value is None else f"{value:.6g}"
        print(f"{key:22s} {text} {units[key]}".rstrip())
    return 0


def run_table2(args: argparse.Namespace) -> int:
    from ptos_servo.closedloop.experiments import other_observer, table2_rows

    table = table2_rows(args.observer, args.compare_observers)
    rows = [row.as_dict(args.compare_observers) for row in table]
    if args.json:
        for row in rows:
            print(json.dumps({"observer": args.observer, **row}))
        return 0
    columns = [k for k in rows[0] if k != "target"]
    print(f"Table 2: settling time [s] into +-2 % (observer {args.observer!r}"
          + (f", *_other_observer: {other_observer(args.observer)!r})" if args.compare_observers else ")"))
    print(f"{'target':>8s} " + " ".join(f"{c:>{max(10, len(c))}s}" for c in columns))
    for entry, row in zip(table, rows):
        cells = [f"{_cell(row[c], '.4f'):>{max(10, len(c))}s}" for c in columns]
        print(f"{entry.target / math.pi:6.0f}pi " + " ".join(cells))
    return 0


def _cell(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def run_compare(args: argparse.Namespace) -> int:
    from ptos_servo.closedloop.experiments import compare_rows, matched_cascade

    ptos = ptos_params(args)
    cascade = matched_cascade(ptos, args.omega_c, args.cascade_alpha)
    rows = compare_rows(ptos, cascade, plant_setup(args))
    if args.json:
        for row in rows:
            print(json.dumps({"plant": args.plant, **row.as_dict()}))
        return 0
    print(f"PTOS vs cascaded P/PI with trapezoidal profile on the {args.plant}: settling time [s] into"
          " +-2 %, overshoot [%], steady-state error [rad] (max |e| over the last 50 ms)")
    header = ("target", "T_L[Nm]", "ptos_ts", "ptos_os%", "ptos_ess", "casc_ts", "casc_os%", "casc_ess",
              "limit", "casc/ptos")
    print(" ".join(f"{h:>9s}" for h in header))
    for row in rows:
        cells = [f"{row.target / math.pi:7.0f}pi", f"{row.load_torque:9.4f}"]
        for ts, overshoot, error in ((row.ptos_settling_time, row.ptos_overshoot_percent,
                                      row.ptos_steady_state_error),
                                     (row.cascade_settling_time, row.cascade_overshoot_percent,
                                      row.cascade_steady_state_error)):
            cells += [f"{_cell(ts, '.4f'):>9s}", f"{overshoot:9.2f}", f"{error:9.2e}"]
        cells += [f"{row.limit:9.4f}", f"{_cell(row.ratio_cascade_ptos, '.3f'):>9s}"]
        print(" ".join(cells))
    return 0
