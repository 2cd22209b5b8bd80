"""The Eq. 11 trilinear spring: backbone, unloading, dissipation."""

from __future__ import annotations

import numpy as np
import pytest

from numerical_structure.errors import StructureParameterError
from numerical_structure.springs import LinearSpring, TrilinearParameters, trilinear_spring

pytestmark = pytest.mark.unit

P = TrilinearParameters()


def drive(spring, path):
    return np.array([spring.update(d) for d in path])


@pytest.mark.parametrize('lo,hi,slope', [
    (0.0, 0.03, 1.0), (0.03, 0.045, 0.5), (0.045, 0.2, 0.05),
], ids=['elastic', 'second-branch', 'third-branch'])
def test_backbone_slopes(lo, hi, slope):
    s = trilinear_spring(P)
    path = np.linspace(0.0, 0.2, 20001)
    f = drive(s, path)
    inside = (path > lo + 1e-4) & (path < hi - 1e-4)
    k = np.diff(f)[inside[1:]] / np.diff(path)[inside[1:]]
    np.testing.assert_allclose(k, slope * P.k1, rtol=1e-9)


def test_backbone_corner_forces():
    s = trilinear_spring(P)
    f = dict(zip((0.03, 0.045), drive(s, [0.03, 0.045])))
    assert f[0.03] == pytest.approx(P.k1 * 0.03)
    assert f[0.045] == pytest.approx(P.k1 * 0.03 + 0.5 * P.k1 * 0.015)


def test_unloading_slope_is_k1():
    s = trilinear_spring(P)
    drive(s, np.linspace(0.0, 0.1, 1001))
    f_peak = s.update(0.1)
    f_after = s.update(0.1 - 0.01)
    assert (f_peak - f_after) / 0.01 == pytest.approx(P.k1)


def test_excess_force_zero_while_elastic():
    s = trilinear_spring(P)
    drive(s, np.linspace(0, 0.029, 100))
    assert s.excess() == pytest.approx(0.0)
    assert s.stays_elastic(0.0295)
    assert not s.stays_elastic(0.031)


@pytest.mark.parametrize('amp', [0.01, 0.04, 0.1, 0.2], ids=lambda a: f'amp{a}')
def test_energy_dissipated_over_closed_cycles_is_non_negative(amp):
    s = trilinear_spring(P)
    t = np.linspace(0.0, 3.0, 30001)
    path = amp * np.sin(2 * np.pi * t) * np.minimum(1.0, t)
    f = drive(s, path)
    # close the cycle: last full period, from a zero crossing back to it
    one = t >= 2.0
    work = np.trapezoid(f[one], path[one])
    assert work >= -1e-9 * P.k1 * amp**2
    if amp > P.delta11:
        assert work > 0.0                      # yielding cycles dissipate


def test_linear_spring_is_linear():
    s = LinearSpring(10.0)
    assert s.update(0.5) == pytest.approx(5.0)
    assert s.excess() == 0.0


@pytest.mark.parametrize('kw,match', [
    ({'delta11': 0.05, 'delta12': 0.04}, 'delta11 < delta12'),
    ({'r11': 0.01, 'r12': 0.05}, 'r11 > r12'),
    ({'k1': -1.0}, 'k1 must be > 0'),
], ids=['limits', 'ratios', 'stiffness'])
def test_bad_parameters_raise(kw, match):
    with pytest.raises(StructureParameterError, match=match):
        trilinear_spring(TrilinearParameters(**kw))
