"""Acceptance: the nine cases of paper Table 1 (numerical simulation, JMA Kobe NS, with noise)."""

from __future__ import annotations

import pytest

from shake_table_experiment.case import Case
from shake_table_experiment.simulation import simulate

from shake_table_paper.results import TABLE1 as PAPER_TABLE1

pytestmark = pytest.mark.unit

WINDOW = (0.0, 40.0)


@pytest.fixture(scope='module')
def table1(kobe_ns):
    return {key: simulate(Case(record=str(kobe_ns), amplitude=key[0], structure=key[1], controller=key[2],
                               window=WINDOW)).scores
            for key in PAPER_TABLE1}


@pytest.mark.parametrize('amp', [0.5, 0.8, 1.0], ids=lambda a: f'{int(a * 100)}pct')
def test_nonlinear_nsbc(table1, amp):
    s = table1[(amp, 'nonlinear', 'nsbc')]
    assert s.s_f >= 99.5 and s.s_t >= 99.0


@pytest.mark.parametrize('amp', [0.5, 0.8, 1.0], ids=lambda a: f'{int(a * 100)}pct')
def test_linear_ibc(table1, amp):
    s = table1[(amp, 'linear', 'ibc')]
    assert s.s_f >= 99.8 and s.s_t >= 99.0


@pytest.mark.parametrize('amp', [0.5, 0.8, 1.0], ids=lambda a: f'{int(a * 100)}pct')
def test_nonlinear_ibc_close_to_paper(table1, amp):
    s = table1[(amp, 'nonlinear', 'ibc')]
    assert abs(s.s_t - PAPER_TABLE1[(amp, 'nonlinear', 'ibc')][1]) <= 3.0


def test_nonlinear_ibc_degrades_with_amplitude(table1):
    st = [table1[(a, 'nonlinear', 'ibc')].s_t for a in (0.5, 0.8, 1.0)]
    sf = [table1[(a, 'nonlinear', 'ibc')].s_f for a in (0.5, 0.8, 1.0)]
    assert st[0] > st[1] > st[2]
    assert sf[0] > sf[1] > sf[2]
