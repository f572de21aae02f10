"""Figures: content of the four-panel and dq figures, not only that a PNG was written."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ptos_servo.analysis.figures import (
    dq_panel, four_panel, normalised_position, pi_label, run_label, write_figures)
from ptos_servo.analysis.run_data import MotorData, RunData


def first_order_run(target: float, v_max: float, tau: float = 0.03, dq: bool = False) -> RunData:
    t = np.arange(0.0, 0.4, 0.002)
    y = target * (1.0 - np.exp(-t / tau))
    v = target / tau * np.exp(-t / tau)
    motor = None
    if dq:
        motor = MotorData(t=t, speed=v, iq=np.full_like(t, 1.0), id=np.zeros_like(t),
                          uq=np.full_like(t, 20.0), ud=np.full_like(t, -1.0),
                          load_torque=np.full_like(t, 0.1))
    return RunData(t=t, r=np.full_like(t, target), y=y, v_hat=v, d_hat=np.full_like(t, 0.2),
                   u=np.clip(v / 50.0, -1.5, 1.5), mode=np.ones_like(t), motor=motor,
                   label=run_label(target, v_max))


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    import matplotlib.pyplot as plt

    plt.close("all")


def test_labels_write_targets_as_multiples_of_pi() -> None:
    assert pi_label(4 * math.pi) == "4π" and pi_label(math.pi) == "π"
    assert pi_label(math.pi / 2) == "π/2" and pi_label(-2 * math.pi) == "-2π"
    assert pi_label(1.0) == "1"
    assert run_label(4 * math.pi, 100.0) == "4π, v_m=100"
    assert run_label(2 * math.pi) == "2π, v_m=∞"


def test_normalised_position_goes_from_zero_to_one_per_move() -> None:
    run = first_order_run(4 * math.pi, math.inf)
    norm = normalised_position(run)
    assert norm[0] == 0.0
    assert norm[-1] == pytest.approx(1.0, abs=1e-4)
    np.testing.assert_allclose(norm, run.y / (4 * math.pi), rtol=1e-12)


def test_four_panel_has_one_line_per_run_units_and_legend() -> None:
    runs = [first_order_run(2 * math.pi, math.inf), first_order_run(4 * math.pi, 100.0),
            first_order_run(8 * math.pi, 100.0, tau=0.05)]
    fig = four_panel(runs, title="Table 2")
    axes = fig.get_axes()
    assert len(axes) == 4
    for ax in axes:
        assert len(ax.get_lines()) == 3
        assert "[" in ax.get_ylabel() and ax.get_title()
    assert all("[s]" in ax.get_xlabel() for ax in axes[2:])
    assert [ax.get_title()[:3] for ax in axes] == ["(a)", "(b)", "(c)", "(d)"]
    assert "rad/s" in axes[1].get_ylabel() and "[A]" in axes[2].get_ylabel()
    legend = [text.get_text() for text in axes[0].get_legend().get_texts()]
    assert legend[:3] == ["2π, v_m=∞", "4π, v_m=100", "8π, v_m=100"]
    colours = {line.get_color() for line in axes[0].get_lines()}
    assert len(colours) == 3
    # panel (a) plots the normalised position, panel (d) the disturbance estimate
    np.testing.assert_allclose(axes[0].get_lines()[1].get_ydata(), runs[1].y / (4 * math.pi))
    np.testing.assert_allclose(axes[3].get_lines()[0].get_ydata(), 0.2)


def test_dq_panel_only_for_runs_with_motor_state() -> None:
    assert dq_panel([first_order_run(math.pi, math.inf)]) is None
    runs = [first_order_run(math.pi, math.inf, dq=True), first_order_run(2 * math.pi, math.inf),
            first_order_run(4 * math.pi, math.inf, dq=True)]
    fig = dq_panel(runs)
    ax_i, ax_u = fig.get_axes()
    assert len(ax_i.get_lines()) == 4 and len(ax_u.get_lines()) == 4  # (i_q, i_d) x 2 runs
    assert "[A]" in ax_i.get_ylabel() and "[V]" in ax_u.get_ylabel()
    labels = [t.get_text() for t in ax_u.get_legend().get_texts()]
    assert labels == ["π, v_m=∞: u_q", "π, v_m=∞: u_d", "4π, v_m=∞: u_q", "4π, v_m=∞: u_d"]
    np.testing.assert_allclose(ax_u.get_lines()[0].get_ydata(), 20.0)


def test_write_figures_writes_readable_pngs(tmp_path) -> None:
    import matplotlib.image as mpimg

    runs = [first_order_run(math.pi, math.inf, dq=True), first_order_run(2 * math.pi, 100.0)]
    written = write_figures(runs, tmp_path / "plots")
    names = sorted(p.rsplit("/", 1)[-1] for p in written)
    assert names == ["moves.png", "moves_dq.png"]
    for path in written:
        image = mpimg.imread(path)
        assert image.shape[:2] == (960, 1200)  # 10 x 8 in at 120 dpi
        assert image[..., :3].std() > 0.05  # not blank
