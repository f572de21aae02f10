"""``ptos design [--config FILE] [--json] [--plot OUT.png]``: gains and margins of a design.

Prints the derived gains (k1, k2, J_p, omega_n, e_m), the observer poles (z and s), and the
sampled-data linear-zone loop with the observer at T (:mod:`ptos_servo.core.design`): its
poles, the range of b_plant / b over which it is stable and its delay margin. ``--plot``
writes the stability map (b_plant / b x input delay: unstable / overshoot > 2 % / fine).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "design", help="derived gains, observer poles, stability margins of a design",
        description="Gains, observer poles and the sampled linear-zone loop's poles, stable "
                    "b_plant/b range and delay margin for the controller parameters.")
    parser.add_argument("--config", type=Path, metavar="FILE",
                        help="ROS parameter file with a controller section (default: the paper's)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--plot", type=Path, metavar="OUT.png", help="write the stability map")
    parser.set_defaults(handler=run)


def _z(pair: list[float]) -> str:
    return f"{pair[0]:.6f}{pair[1]:+.6f}j"


def _bound(x: float | None, fallback: str) -> str:
    return fallback if x is None else f"{x:.4f}"


def _modelled(lp: dict[str, Any]) -> str:
    """The delay margin's reference: beyond the modelled input_delay, and its shortfall."""
    tau = lp.get("input_delay", 0.0)
    if not tau:
        return ""
    below = lp.get("delay_margin_below")
    short = "stable down to no delay" if below is None else f"unstable {below * 1e3:.3f} ms below it"
    return f" beyond the modelled input_delay {tau * 1e3:.3f} ms ({short})"


def format_report(report: dict[str, Any], T: float) -> str:
    """The text ``ptos design`` prints for :func:`ptos_servo.core.design.analyse`'s result."""
    g, o, lp = report["gains"], report["observer"], report["loop"]
    e_m = "inf (no speed limit)" if g["e_m"] is None else f"{g['e_m']:.4f} rad"
    margin = lp["delay_margin"]
    lines = [
        "gains (5)-(6), (8), (20):",
        f"  k1 = {g['k1']:.5f} A/rad   k2 = {g['k2']:.5f} A s/rad   J_p = {g['J_p']:.3f} rad/s",
        f"  omega_n = {g['omega_n']:.3f} rad/s   e_m = {e_m}",
        "observer poles:",
        "  z: " + ", ".join(_z(z) for z in o["z"]),
        "  s: " + ", ".join(_z(s) for s in o["s"]) + " rad/s",
        f"linear-zone loop with the observer at T = {T} s:",
        "  poles z: " + ", ".join(_z(z) for z in lp["poles_z"]),
        "  poles s: " + ", ".join(_z(s) for s in lp["poles_s"]) + " rad/s",
        f"  spectral radius {lp['spectral_radius']:.6f}",
        f"  stable for b_plant/b in ({_bound(lp['b_ratio_low'], '< 1/64')}, "
        f"{_bound(lp['b_ratio_high'], '> 64')})",
        "  delay margin " + ("> 20 T" if margin is None else f"{margin * 1e3:.3f} ms")
        + _modelled(lp)
        + f" (continuous, true state: {lp['delay_margin_state_feedback_continuous'] * 1e3:.3f} ms)",
    ]
    return "\n".join(lines)


def write_map(path: Path, smap: Any, T: float) -> None:
    """The stability map figure (Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    fig, ax = plt.subplots(figsize=(7.5, 5.5), dpi=120)
    cmap = ListedColormap(["#d62728", "#ffbf00", "#2ca02c"])
    delays_ms = smap.input_delay * 1e3
    ax.pcolormesh(delays_ms, smap.b_ratio, smap.classes, cmap=cmap, vmin=-0.5, vmax=2.5,
                  shading="nearest")
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("input delay τ [ms]")
    ax.set_ylabel("b_plant / b")
    ax.set_title(f"linear-zone loop at T = {T * 1e3:g} ms: red unstable, amber overshoot > 2 %, "
                 "green fine", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ptos_servo.core.design import analyse, stability_map
    from ptos_servo.core.params import PtosParams

    params = PtosParams() if args.config is None else PtosParams.from_yaml(args.config)
    report = analyse(params)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(format_report(report, params.T))
    if args.plot:
        margin = report["loop"]["delay_margin"]
        top = 1.5 * margin if margin is not None and math.isfinite(margin) else 10 * params.T
        smap = stability_map(params, np.linspace(0.25, 2.5, 46), np.linspace(0.0, top, 31))
        write_map(args.plot, smap, params.T)
        print(f"ptos design: wrote {args.plot}", file=sys.stderr)
    return 0
