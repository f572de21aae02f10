"""``ptos identify BAG [--json] [--plot OUT.png]``: b, friction and load from a recorded run.

Reads the bag's encoder samples and the i_q commands answering them, fits the sampled
model of :mod:`ptos_servo.analysis.identify` (least squares on windowed second differences
of the position) and prints b with its confidence interval, the viscous and Coulomb
friction and the constant load (as equivalent currents, and in N m with ``--k-t``), the
estimated input delay and the fit's residual. ``--plot`` writes the fit-quality figure.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "identify", help="identify b, friction and load from a recorded run",
        description="Least-squares identification of the plant gain b = k_t/J, viscous and "
                    "Coulomb friction and a constant load from a bag's encoder and i_q "
                    "command topics, with confidence intervals.")
    parser.add_argument("bag", type=Path, metavar="BAG", help="bag directory or .mcap file")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--plot", type=Path, metavar="OUT.png", help="write the fit-quality figure")
    parser.add_argument("--encoder-topic", default="encoder", metavar="TOPIC")
    parser.add_argument("--command-topic", default="iq_command", metavar="TOPIC")
    parser.add_argument("--half-width", type=int, default=5, metavar="H",
                        help="window half width in samples (default %(default)s)")
    parser.add_argument("--tau", type=float, default=None,
                        help="input delay [s] (default: estimated in [0, 2T])")
    parser.add_argument("--v-min", type=float, default=1.0,
                        help="leave out windows slower than this [rad/s] (default %(default)s)")
    parser.add_argument("--confidence", type=float, default=0.95,
                        help="confidence level of the intervals (default %(default)s)")
    parser.add_argument("--k-t", type=float, default=None,
                        help="torque constant [N m/A] to also print friction and load in N m")
    parser.set_defaults(handler=run)


def format_result(result: Any, k_t: float | None) -> str:
    """The text ``ptos identify`` prints."""
    ci = result.ci
    level = f"{100 * result.confidence:g} %"
    lines = [
        f"b = {result.b:.2f} ± {ci['b']:.2f} rad/(s^2 A)  ({level} interval)",
        f"viscous  a_v = {result.a_v:.4g} ± {ci['a_v']:.2g} 1/s      "
        f"= {result.viscous:.4g} A s/rad",
        f"coulomb  a_c = {result.a_c:.4g} ± {ci['a_c']:.2g} rad/s^2  = {result.coulomb:.4g} A",
        f"load     a_L = {result.a_L:.4g} ± {ci['a_L']:.2g} rad/s^2  = {result.load:.4g} A",
        f"input delay tau = {result.tau * 1e3:.3f} ms, T = {result.T * 1e3:.3f} ms, "
        f"{result.windows} windows of ±{result.half_width} samples",
        f"residual rms {result.rms_residual * 1e3:.4f} mrad (position noise it implies: "
        f"{result.noise_std * 1e3:.4f} mrad)",
    ]
    if k_t is not None:
        lines.append(f"with k_t = {k_t} N m/A: J = {k_t / result.b:.4g} kg m^2, viscous "
                     f"{result.viscous * k_t:.4g} N m s/rad, coulomb {result.coulomb * k_t:.4g} "
                     f"N m, load {result.load * k_t:.4g} N m")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from ptos_servo.analysis.identify import identify, samples_from_bag, write_figure

    y, u, T, t0 = samples_from_bag(args.bag, args.encoder_topic, args.command_topic)
    result = identify(y, u, T, half_width=args.half_width, tau=args.tau, v_min=args.v_min,
                      confidence=args.confidence, t0=t0)
    if args.json:
        out = result.as_dict() | {"bag": str(args.bag)}
        if args.k_t is not None:
            out["k_t"] = args.k_t
            out["J"] = args.k_t / result.b
        print(json.dumps(out, indent=2))
    else:
        print(format_result(result, args.k_t))
    if args.plot:
        write_figure(result, args.plot, title=args.bag.name)
        print(f"ptos identify: wrote {args.plot}", file=sys.stderr)
    return 0
