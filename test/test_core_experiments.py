"""The offline experiments of :mod:`ptos_servo.closedloop.experiments` (no ROS, no CLI):
single moves on both plants, the plant set-up, the Table 2 and comparison rows' shape.

Table 2 against the paper: test_core_table2.py; PTOS against the cascade: test_core_baseline.py.
"""

import math
from dataclasses import replace

import pytest

from ptos_servo.closedloop.experiments import (
    COMPARE_LOAD_CURRENT,
    PlantSetup,
    Table2Row,
    auto_duration,
    compare_rows,
    matched_cascade,
    other_observer,
    single_move,
    table2_rows,
)
from ptos_servo.core.limits import band_entry_time
from ptos_servo.core.params import PtosParams
from ptos_servo.errors import ParameterError
from ptos_sim.double_integrator import DoubleIntegrator
from ptos_sim.params import PmsmConfig
from ptos_sim.pmsm import PmsmPlant

COUNT = 2 * math.pi / 10000  # one encoder count of the rig [rad]


def test_single_move_with_speed_limit_and_disturbance() -> None:
    params = PtosParams(v_max=100.0, zeta=0.8, y_l=1.2, alpha=0.95, omega_o=110.0, observer="zoh")
    m = single_move(params, PlantSetup(disturbance=0.2), 12.566, 0.8)
    assert m.target == 12.566 and m.speed_excess_percent <= 2.0
    assert 0.15 < m.settling_time < 0.2 and m.steady_state_error <= 1e-6


def test_controller_b_error_leaves_the_plant_nominal() -> None:
    # PtosParams.b changes only the controller (Fig. 14): slower than nominal, settles, small overshoot
    nominal = single_move(PtosParams(), PlantSetup(), 3.14159)
    low = single_move(PtosParams(b=840.0), PlantSetup(), 3.14159)
    matched_config = replace(PmsmConfig(), motor=replace(PmsmConfig().motor, b=840.0))
    matched = single_move(PtosParams(b=840.0), PlantSetup(config=matched_config), 3.14159)
    assert nominal.settling_time < low.settling_time <= 2 * nominal.settling_time
    assert low.overshoot_percent <= 6.0
    assert matched.settling_time != low.settling_time


def test_single_move_on_pmsm_with_load() -> None:
    target = 2 * math.pi
    pmsm = single_move(PtosParams(), PlantSetup(kind="pmsm", load_torque=0.24), target)
    assert pmsm.settling_time == pytest.approx(0.142, abs=0.01)
    assert pmsm.overshoot_percent <= 2.0
    assert pmsm.steady_state_error <= 2 * COUNT
    # the same load on the double integrator is d = -T_L/k_t: close, not identical
    di = single_move(PtosParams(), PlantSetup(load_torque=0.24), target)
    assert di.settling_time == pytest.approx(pmsm.settling_time, abs=0.01)
    assert di.settling_time != pmsm.settling_time


def test_single_move_default_duration_and_bad_targets() -> None:
    params = PtosParams()
    theta = 4 * math.pi
    assert auto_duration(params, theta) == 3 * band_entry_time(theta, 1120.0, 1.5) + 0.4
    for bad in (0.0, math.nan, math.inf):
        with pytest.raises(ParameterError, match="target"):
            single_move(params, PlantSetup(), bad)
    with pytest.raises(ParameterError, match="duration"):
        single_move(params, PlantSetup(), 1.0, 0.0)


def test_plant_setup_builds_the_simulator_nodes_plants_at_rest() -> None:
    di = PlantSetup(disturbance=0.1, load_torque=0.0712).build()
    assert isinstance(di, DoubleIntegrator) and di.counts_per_rev is None  # exact position
    assert di.position == 0.0 and di.speed == 0.0
    # d = 0.1 A less T_L / k_t = 0.0712 / 0.712 = 0.1 A: no net disturbance
    assert di.disturbance == pytest.approx(0.0, abs=1e-15)
    pmsm_setup = PlantSetup(kind="pmsm", disturbance=0.1)
    assert pmsm_setup.total_load == pytest.approx(-0.1 * PmsmConfig().motor.k_t)
    assert isinstance(pmsm_setup.build(), PmsmPlant)
    assert PlantSetup().with_load(0.3).with_load(0.1).load_torque == pytest.approx(0.4)
    with pytest.raises(ParameterError, match="kind"):
        PlantSetup(kind="double-integrator")  # the CLI canonicalises the spelling, the library does not
    with pytest.raises(ParameterError, match="load_torque"):
        PlantSetup(load_torque=math.nan)


def test_table2_row_dict_and_ratios() -> None:
    (row,) = table2_rows(targets=(2,))
    assert isinstance(row, Table2Row) and row.target == 2 * math.pi
    assert row.ptos_other_observer is None and row.ptos_vm100_other_observer is None
    keys = list(row.as_dict())
    assert keys == ["target", "paper_ptos", "paper_ptos_vm100", "ptos", "ptos_vm100", "toc",
                    "limit", "limit_vm100", "ratio_ptos_limit", "ratio_ptos_vm100_limit"]
    assert list(row.as_dict(True))[-2:] == ["ptos_other_observer", "ptos_vm100_other_observer"]
    assert row.ratio_ptos_vm100_limit == row.ptos_vm100 / row.limit_vm100
    assert other_observer("zoh") == "paper" and other_observer("paper") == "zoh"


def test_matched_cascade_and_compare_rows_shape() -> None:
    ptos = PtosParams(v_max=100.0)
    cascade = matched_cascade(ptos)
    assert (cascade.b, cascade.u_max, cascade.T, cascade.v_max) == (ptos.b, ptos.u_max, ptos.T, 100.0)
    assert cascade.omega_c == pytest.approx(ptos.omega_o)
    assert matched_cascade(ptos, omega_c=80.0).omega_c == pytest.approx(80.0)
    rows = compare_rows(ptos, cascade, PlantSetup(load_torque=0.01), targets=(1,))
    assert [r.load_torque for r in rows] == [0.01, pytest.approx(0.01 + COMPARE_LOAD_CURRENT * 0.712)]
    for r in rows:
        assert r.limit == band_entry_time(math.pi, 1120.0, 1.5, 100.0)
        assert r.as_dict()["ratio_cascade_ptos"] == r.cascade_settling_time / r.ptos_settling_time
