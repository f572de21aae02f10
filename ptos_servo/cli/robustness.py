"""``ptos robustness``: Monte-Carlo percentiles of settling, overshoot and error.

See :mod:`ptos_servo.tuning.robustness` for the draws. Writes report.md, report.json and
histograms.png to ``--out`` and prints the percentile table.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("robustness", help="Monte-Carlo study over b, loads, noise and delay")
    parser.add_argument("--n", type=int, default=1000, help="number of random scenarios")
    parser.add_argument("--config", type=Path, default=None,
                        help="ROS-style parameter file of the controller (default: the paper's gains)")
    parser.add_argument("--plant", choices=("pmsm", "double-integrator"), default="pmsm")
    parser.add_argument("--seed", type=int, default=0, help="seed of the draws (same seed, same report)")
    parser.add_argument("--out", type=Path, default=Path("robustness"), help="output directory")
    parser.set_defaults(handler=run_robustness)


def run_robustness(args: argparse.Namespace) -> int:
    from ptos_servo.core.params import PtosParams
    from ptos_servo.errors import UserError
    from ptos_servo.tuning.robustness import run_study, write_report

    if args.n < 1 or args.seed < 0:
        raise UserError("--n must be >= 1 and --seed >= 0")
    params = PtosParams.from_yaml(args.config) if args.config else PtosParams()
    study = run_study(args.n, params, args.plant, args.seed)
    path = write_report(study, params, args.plant, args.seed, args.out)
    print(path.read_text(encoding="utf-8"))
    return 0
