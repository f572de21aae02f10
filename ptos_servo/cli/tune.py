"""``ptos tune``: robust automatic tuning of zeta, y_l, alpha, omega_o (and k_p).

Scores the controller over a scenario set (targets pi..16pi, b_plant/b in {0.75, 1, 1.25},
no load and rated load, no delay and the measured latency 0.7 ms, the rig's encoder) with the
closed-loop batch simulator, minimises the worst settling ratio to the physical limit subject
to overshoot <= 2 % and speed excess <= 2 % everywhere, and writes the tuned parameter file,
a markdown report and a figure. See :mod:`ptos_servo.tuning`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("tune", help="tune the PTOS gains for the worst case of a scenario set")
    parser.add_argument("--config", type=Path, default=None,
                        help="ROS-style parameter file with the start (default: the paper's gains)")
    parser.add_argument("--plant", choices=("pmsm", "double-integrator"), default="pmsm")
    parser.add_argument("--out", type=Path, default=Path("tuned.yaml"), help="tuned parameter file")
    parser.add_argument("--report", type=Path, default=None,
                        help="markdown report (default: beside --out, <stem>_report.md, and a .png)")
    parser.add_argument("--max-time", type=float, default=270.0, help="wall-time budget [s]")
    parser.add_argument("--max-evaluations", type=int, default=400, help="evaluation budget")
    parser.set_defaults(handler=run_tune)


def run_tune(args: argparse.Namespace) -> int:
    from ptos_servo.core.params import PtosParams
    from ptos_servo.errors import UserError
    from ptos_servo.tuning.report import goal_lines, write_params, write_report
    from ptos_servo.tuning.scenarios import ScenarioSet
    from ptos_servo.tuning.tuner import tune

    if args.max_time <= 0 or args.max_evaluations < 1:
        raise UserError("--max-time must be > 0 and --max-evaluations >= 1")
    start = PtosParams.from_yaml(args.config) if args.config else PtosParams()
    scenario_set = ScenarioSet(plant=args.plant)
    tty = sys.stderr.isatty()

    def progress(line: str) -> None:
        print(("\r" + line) if tty else line, end="" if tty else "\n", file=sys.stderr, flush=True)

    print(f"tuning on {len(scenario_set.scenarios(start))} {args.plant} scenarios "
          f"(budget {args.max_time:g} s, {args.max_evaluations} evaluations)", file=sys.stderr)
    result = tune(start, scenario_set, max_time=args.max_time, max_evaluations=args.max_evaluations,
                  progress=progress)
    if tty:
        print(file=sys.stderr)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    report = args.report or args.out.with_name(args.out.stem + "_report.md")
    write_params(result.best, args.out,
                 f"ptos tune --plant {args.plant}: worst settling ratio "
                 f"{result.start_evaluation.worst_ratio:.4f} -> {result.best_evaluation.worst_ratio:.4f}")
    write_report(result, args.plant, report, report.with_suffix(".png"))
    print("\n".join(goal_lines(result, args.plant)))
    print(f"wrote {args.out}, {report}")
    return 0
