"""The paper's Table 2 (simulation, nominal double integrator): settling times within +-3 ms."""

import math

import pytest

from ptos_servo.closedloop.experiments import table2_rows
from ptos_servo.core.limits import band_entry_time, toc_time
from ptos_servo.core.paper import TABLE2_PTOS as PAPER_PTOS
from ptos_servo.core.paper import TABLE2_PTOS_VM100 as PAPER_PTOS_VM100

TOL = 0.003  # s


@pytest.fixture(scope="module")
def rows():
    return {round(r.target / math.pi): r for r in table2_rows("zoh", compare_observers=True)}


@pytest.mark.parametrize("m", [2, 4, 8, 16])
def test_ptos_row(rows, m):
    assert rows[m].ptos == pytest.approx(PAPER_PTOS[m], abs=TOL)


@pytest.mark.parametrize("m", [2, 4, 8, 16])
def test_ptos_vm100_row(rows, m):
    assert rows[m].ptos_vm100 == pytest.approx(PAPER_PTOS_VM100[m], abs=TOL)


def test_toc_row_is_the_papers(rows):
    # the paper's TOC row: 0.122 0.173 0.245 0.346
    for m, value in zip((2, 4, 8, 16), (0.122, 0.173, 0.245, 0.346)):
        assert rows[m].toc == pytest.approx(value, abs=6e-4)


def test_no_result_beats_the_physical_limit(rows):
    for m, r in rows.items():
        assert r.limit == band_entry_time(m * math.pi, 1120.0, 1.5)
        assert r.limit < r.toc == toc_time(m * math.pi, 1120.0, 1.5)
        assert r.ptos > r.limit and r.ptos_vm100 > r.limit_vm100
        assert r.ratio_ptos_limit == pytest.approx(r.ptos / r.limit)


def test_paper_observer_variant_is_about_half_slower_at_2pi(rows):
    # the equations sheet: the continuous observer held over the sample settles 2 pi ~50 % slower
    ratio = rows[2].ptos_other_observer / rows[2].ptos
    assert 1.35 < ratio < 1.7
    assert rows[1].paper_ptos is None


def test_paper_observer_variant_is_slower_at_every_target(rows):
    for r in rows.values():
        assert r.ptos_other_observer > r.ptos
