"""Figures in the paper's style (Figs. 5-14), several runs overlaid, one colour a run.

* :func:`four_panel`: (a) position normalised by the target, per move (y − y0)/(target − y0),
  (b) speed [rad/s] (true speed when recorded, else v_hat), (c) control current u [A],
  (d) disturbance estimate d_hat [A]; one line a run in each panel.
* :func:`dq_panel` (Fig. 13): dq currents iq (solid), id (dashed) [A] and voltages uq (solid),
  ud (dashed) [V] of the runs that recorded the motor state.

Time is measured from each run's first move (its first sample if it has none), so runs of
different lengths line up. matplotlib's Agg backend; figures ~10 × 8 in at 120 dpi.
"""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path
from typing import Sequence

import numpy as np

from ptos_servo.analysis.moves import split_moves
from ptos_servo.analysis.run_data import RunData
from ptos_servo.core.metrics import MIN_STEP

FIGSIZE = (10.0, 8.0)
DPI = 120


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def pi_label(angle: float) -> str:
    """``angle`` [rad] as a multiple of π when it is one (``"4π"``, ``"π/2"``), else ``"1.23"``."""
    ratio = Fraction(angle / math.pi).limit_denominator(8)
    if abs(float(ratio) * math.pi - angle) > 1e-6 * max(1.0, abs(angle)) or ratio == 0:
        return f"{angle:.3g}"
    num = {1: "", -1: "-"}.get(ratio.numerator, str(ratio.numerator))
    return f"{num}π" + (f"/{ratio.denominator}" if ratio.denominator != 1 else "")


def run_label(target: float, v_max: float = math.inf) -> str:
    """Legend label of a run, e.g. ``"4π, v_m=100"`` (``"4π, v_m=∞"`` without a speed limit)."""
    return f"{pi_label(target)}, v_m={'∞' if math.isinf(v_max) else f'{v_max:g}'}"


def normalised_position(run: RunData, min_step: float = MIN_STEP) -> np.ndarray:
    """Per move, (y − y0)/(target − y0) over its window; NaN before the first move."""
    out = np.full(len(run), math.nan)
    for seg in split_moves(run, min_step):
        out[seg.k0:seg.k1] = (run.y[seg.k0:seg.k1] - seg.y0) / (seg.target - seg.y0)
    return out


def _origin(run: RunData, min_step: float) -> float:
    segments = split_moves(run, min_step)
    return float(run.t[segments[0].k0]) if segments else float(run.t[0])


def _labels(runs: Sequence[RunData]) -> list[str]:
    return [run.label or f"run {i + 1}" for i, run in enumerate(runs)]


def four_panel(runs: Sequence[RunData], title: str = "Point-to-point moves",
               min_step: float = MIN_STEP):
    """The (a)-(d) figure of ``runs`` (module docstring); returns the matplotlib Figure."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=FIGSIZE, dpi=DPI, sharex=True)
    ax_y, ax_v, ax_u, ax_d = axes.ravel()
    for i, (run, label) in enumerate(zip(runs, _labels(runs))):
        colour = f"C{i % 10}"
        t0 = _origin(run, min_step)
        ts, speed = run.speed
        ax_y.plot(run.t - t0, normalised_position(run, min_step), color=colour, label=label)
        ax_v.plot(ts - t0, speed, color=colour, label=label)
        ax_u.plot(run.t - t0, run.u, color=colour, label=label)
        ax_d.plot(run.t - t0, run.d_hat, color=colour, label=label)
    ax_y.axhspan(0.98, 1.02, color="0.85", zorder=0, label="±2 % band")
    panels = ((ax_y, "(a) position / target", "normalised position (y−y0)/(r−y0) [-]"),
              (ax_v, "(b) speed", "speed [rad/s]"),
              (ax_u, "(c) control current", "control current u [A]"),
              (ax_d, "(d) disturbance estimate", "disturbance estimate d̂ [A]"))
    for ax, name, ylabel in panels:
        ax.set_title(name)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.4)
    for ax in (ax_u, ax_d):
        ax.set_xlabel("time [s]")
    ax_y.legend(loc="lower right", fontsize="small")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def dq_panel(runs: Sequence[RunData], title: str = "dq currents and voltages (Fig. 13)",
             min_step: float = MIN_STEP):
    """Fig. 13's dq panel of the runs with a recorded motor state; None if no run has one."""
    chosen = [(run, label) for run, label in zip(runs, _labels(runs))
              if run.motor is not None and run.motor.has_dq]
    if not chosen:
        return None
    plt = _pyplot()
    fig, (ax_i, ax_u) = plt.subplots(2, 1, figsize=FIGSIZE, dpi=DPI, sharex=True)
    for i, (run, label) in enumerate(chosen):
        colour, motor = f"C{i % 10}", run.motor
        assert motor is not None  # chosen: the runs with a motor state
        t = motor.t - _origin(run, min_step)
        ax_i.plot(t, motor.iq, color=colour, label=f"{label}: i_q")
        ax_i.plot(t, motor.id, color=colour, linestyle="--", label=f"{label}: i_d")
        ax_u.plot(t, motor.uq, color=colour, label=f"{label}: u_q")
        ax_u.plot(t, motor.ud, color=colour, linestyle="--", label=f"{label}: u_d")
    for ax, name, ylabel in ((ax_i, "(a) dq currents", "current [A]"),
                             (ax_u, "(b) dq voltages", "voltage [V]")):
        ax.set_title(name)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.4)
        ax.legend(loc="upper right", fontsize="small")
    ax_u.set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def write_figures(runs: Sequence[RunData], out_dir: str | Path, stem: str = "moves",
                  title: str = "Point-to-point moves") -> dict[str, object]:
    """Write ``<stem>.png`` (four panels) and ``<stem>_dq.png`` (when motor dq state exists)
    into ``out_dir`` (created); returns ``{path: Figure}`` of what was written."""
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, object] = {}
    for suffix, fig in (("", four_panel(runs, title)), ("_dq", dq_panel(runs))):
        if fig is None:
            continue
        path = out / f"{stem}{suffix}.png"
        fig.savefig(path)
        plt.close(fig)
        written[str(path)] = fig
    return written
