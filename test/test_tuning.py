"""ptos tune and ptos robustness on small cases (#13.4, #13.6)."""

import math
import time

import numpy as np
import pytest

from ptos_servo.closedloop.batch_loop import simulate_batch
from ptos_servo.core.limits import band_entry_time
from ptos_servo.core.params import PtosParams
from ptos_servo.tuning.report import write_params, write_report
from ptos_servo.tuning.robustness import draw, run_study
from ptos_servo.tuning.robustness import write_report as write_robustness
from ptos_servo.tuning.scenarios import ScenarioSet, evaluate, is_nominal
from ptos_servo.tuning.tuner import tune

PI = math.pi
SMALL = ScenarioSet(plant="double-integrator", targets=(PI, 4 * PI), b_ratios=(1.0, 1.2),
                    load_fractions=(0.0,), delays=(0.0,))


def test_evaluation_scores_against_the_physical_limit():
    p = PtosParams()
    ev = evaluate(p, SMALL)
    assert len(ev.scenarios) == 4 and sum(is_nominal(s) for s in ev.scenarios) == 2
    for j, s in enumerate(ev.scenarios):
        assert ev.limit[j] == band_entry_time(s.target, s.plant_b, p.u_max, p.v_max)
    # the nominal 4 pi move of Table 2: 0.1727 s
    row = ev.by_target()[4 * PI]
    assert row["nominal_settling"] == pytest.approx(0.1727, abs=1e-3)
    assert row["nominal_ratio"] == pytest.approx(0.1727 / band_entry_time(4 * PI, 1120.0, 1.5), rel=1e-2)
    assert row["worst_settling"] >= row["nominal_settling"]


@pytest.mark.parametrize("theta", [PI, 16 * PI])
@pytest.mark.parametrize("d", [0.3, 0.9])
def test_loaded_limit_is_bang_bang_to_the_band_edge(theta, d):
    b, u_max = 1120.0, 1.5
    a1, a2 = b * (u_max - d), b * (u_max + d)
    t = band_entry_time(theta, b, u_max, d_load=d)
    delta = 0.02 * theta
    v_f = math.sqrt(4 * a2 * delta)  # the speed from which braking at a2 stops at the far edge
    # t = t1 + t2 with v_p = a1 t1, v_f = v_p - a2 t2, covering exactly theta - delta
    v_p = (a2 * t * a1 + v_f * a1) / (a1 + a2)
    t1 = v_p / a1
    t2 = (v_p - v_f) / a2
    assert t1 + t2 == pytest.approx(t, rel=1e-12)
    assert v_p**2 / (2 * a1) + (v_p**2 - v_f**2) / (2 * a2) == pytest.approx(theta - delta, rel=1e-12)
    assert t > band_entry_time(theta, b, u_max)
    # a speed limit the unconstrained peak exceeds makes it longer
    assert band_entry_time(theta, b, u_max, 0.5 * v_p, d_load=d) > t


def test_tuner_improves_a_bad_start_within_a_bounded_time(tmp_path):
    bad = PtosParams(zeta=0.55, y_l=2.5, alpha=0.6, omega_o=45.0)
    simulate_batch(SMALL.scenarios(bad)[:1], 0.01)  # compile (or load) the kernel outside the clock
    t0 = time.monotonic()
    result = tune(bad, SMALL, max_time=90.0, max_evaluations=60, explore=8)
    elapsed = time.monotonic() - t0
    assert elapsed < 150.0 and result.evaluations <= 60
    start_obj = result.start_evaluation.penalised_objective()
    best_obj = result.best_evaluation.penalised_objective()
    assert best_obj < 0.9 * start_obj, (start_obj, best_obj)
    assert result.best_evaluation.feasible.all()
    # the parameter file is what the controller loads
    path = write_params(result.best, tmp_path / "tuned.yaml", "test")
    assert PtosParams.from_yaml(path) == result.best
    report = write_report(result, "double-integrator", tmp_path / "r.md", tmp_path / "r.png")
    text = report.read_text()
    assert "| zeta |" in text and "## Per scenario" in text
    assert ("PASS" in text) or ("FAIL" in text)
    assert (tmp_path / "r.png").stat().st_size > 1000


def test_robustness_same_seed_same_report(tmp_path):
    p = PtosParams()
    a = write_robustness(run_study(24, p, "double-integrator", seed=5), p, "double-integrator", 5, tmp_path / "a")
    b = write_robustness(run_study(24, p, "double-integrator", seed=5), p, "double-integrator", 5, tmp_path / "b")
    c = write_robustness(run_study(24, p, "double-integrator", seed=6), p, "double-integrator", 6, tmp_path / "c")
    assert a.read_text() == b.read_text()
    assert (tmp_path / "a" / "report.json").read_bytes() == (tmp_path / "b" / "report.json").read_bytes()
    assert a.read_text().split("\n", 1)[1] != c.read_text().split("\n", 1)[1]


def test_robustness_draws_within_their_ranges_and_percentiles_match_numpy():
    p = PtosParams()
    scenarios = draw(200, p, "pmsm", seed=1)
    ratios = np.array([s.plant_b / p.b for s in scenarios])
    assert 0.75 <= ratios.min() and ratios.max() <= 1.25
    assert all(0.0 <= s.load <= 0.64 and 0.0 <= s.input_delay <= 0.0007 for s in scenarios)
    study = run_study(16, p, "double-integrator", seed=2)
    again = simulate_batch(study.scenarios, 0.1, record=False)  # same scenarios run again
    assert len(again.metrics.settling_time) == 16
    table = study.table()
    v = study.values["overshoot_percent"]
    assert table["overshoot_percent"]["p50"] == pytest.approx(float(np.percentile(v, 50)))
    assert table["overshoot_percent"]["max"] == pytest.approx(float(v.max()))
