"""numerical_structure's compiled steps (``*_kernel.h``) against its Python cores, every output and every state
variable bit for bit: a change to one equation on one side fails here, in its own package's tests, before the
whole-loop comparison (test_compiled_loop.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kernel_states import assert_same_series, assert_same_state
from numerical_structure import _kernels
from numerical_structure.integrator import HoldIntegrator
from numerical_structure.sdof import SDOFStructure, StructureParameters
from numerical_structure.springs import (BoucWenSpring, LinearSpring, ParallelElastoPlasticSpring,
                                         TrilinearParameters, trilinear_spring)
from numerical_structure.velocity import VelocityFusion

pytestmark = pytest.mark.unit

DT = 0.001
STEPS = 3000


def _table_motion(amplitude: float, seed: int = 3) -> tuple[list[float], list[float], list[float]]:
    """A table displacement, velocity and acceleration of 3 s: two sines and a little seeded noise."""
    t = np.arange(STEPS) * DT
    rng = np.random.default_rng(seed)
    y = amplitude * (np.sin(2 * np.pi * 1.3 * t) + 0.3 * np.sin(2 * np.pi * 7.1 * t)) + 1e-5 * rng.standard_normal(t.size)
    v = np.gradient(y, DT)
    a = np.gradient(v, DT)
    return y.tolist(), v.tolist(), a.tolist()


SPRINGS = {
    'linear': lambda: LinearSpring(25_000.0),
    'trilinear': lambda: trilinear_spring(TrilinearParameters(k1=25_000.0)),
    'parallel-three-elements': lambda: ParallelElastoPlasticSpring(2_000.0, [(9_000.0, 0.004), (6_000.0, 0.011),
                                                                             (3_000.0, 0.02)]),
}


@pytest.mark.parametrize('name', SPRINGS)
def test_spring_kernel_equals_the_law(name: str) -> None:
    spring = SPRINGS[name]()
    drifts = (0.08 * np.sin(np.linspace(0.0, 6.0 * np.pi, 2000)) * np.linspace(0.2, 1.0, 2000)).tolist()
    series, state = _kernels.spring_run(spring.kernel_state(), drifts)
    elastic, excess = [], []
    for d in drifts:
        elastic.append(float(spring.stays_elastic(d)))
        spring.update(d)
        excess.append(spring.excess())
    assert_same_series(elastic, series[0::2], 'stays elastic')
    assert_same_series(excess, series[1::2], 'excess force')
    assert_same_state(spring.kernel_state(), state)
    if name != 'linear':
        assert 0.0 in elastic, 'the drifts never yield the spring: the test would not see the yielding branch'


def test_a_bouc_wen_spring_has_no_kernel() -> None:
    assert BoucWenSpring(25_000.0, 0.1, 0.005).kernel_state() is None


def _sdof_integrator(spring) -> HoldIntegrator:
    m1, c1, k1 = 100.0, 60.0, spring.stiffness
    return HoldIntegrator([[0.0, 1.0], [-k1 / m1, -c1 / m1]], [[0.0, 0.0], [k1 / m1, c1 / m1]], DT, spring=spring,
                          e=[0.0, -1.0 / m1], c_delta=[1.0, 0.0], d_delta=[-1.0, 0.0], substeps=10)


@pytest.mark.parametrize('ramp', [False, True], ids=['held-inputs', 'ramped-inputs'])
@pytest.mark.parametrize('name', ['linear', 'trilinear'])
def test_hold_integrator_kernel_equals_the_integrator(name: str, ramp: bool) -> None:
    integrator = _sdof_integrator(SPRINGS[name]())
    y, v, _ = _table_motion(0.05)
    inputs = [value for pair in zip(y, v) for value in pair]
    starts = [value for pair in zip([0.0] + y[:-1], [0.0] + v[:-1]) for value in pair] if ramp else None
    series, state = _kernels.integrator_run(integrator.kernel_state(), inputs, starts)
    states = []
    for k in range(STEPS):
        u = (y[k], v[k])
        x = integrator.step(u, (starts[2 * k], starts[2 * k + 1]) if ramp else None)
        states += x
    assert_same_series(states, series, 'state')
    assert_same_state(integrator.kernel_state(), state)
    if name == 'trilinear':
        assert integrator.yielded_steps > 0


def test_hold_integrator_kernel_without_a_spring() -> None:
    integrator = HoldIntegrator([[0.0, 1.0], [-400.0, -2.0]], [[0.0], [400.0]], DT)
    u = np.sin(np.arange(500) * 0.05).tolist()
    series, state = _kernels.integrator_run(integrator.kernel_state(), u, None)
    expected = [value for k in range(500) for value in integrator.step((u[k],))]
    assert_same_series(expected, series, 'state')
    assert_same_state(integrator.kernel_state(), state)


@pytest.mark.parametrize('switching_hz', [1.0, 25.0])
def test_velocity_fusion_kernel_equals_eq_6(switching_hz: float) -> None:
    fusion = VelocityFusion(DT, switching_hz)
    fusion.reset(0.001, -0.02)
    y, _, a = _table_motion(0.05)
    series, state = _kernels.fusion_run(fusion.kernel_state(), y, a)
    assert_same_series([fusion.update(yk, ak) for yk, ak in zip(y, a)], series, 'velocity')
    assert_same_state(fusion.kernel_state(), state)


@pytest.mark.parametrize('nonlinear', [True, False], ids=['eq-11-spring', 'linear-spring'])
def test_sdof_kernel_equals_the_structure(nonlinear: bool) -> None:
    structure = SDOFStructure(StructureParameters(nonlinear=nonlinear), DT)
    y, v, a = _table_motion(0.08)
    series, state = _kernels.sdof_run(structure.kernel_state(), y, v)
    force, drift, fk = [], [], []
    for k in range(STEPS):
        response = structure.step(y[k], v[k], a[k])
        force.append(response.force)
        drift.append(response.drift)
        fk.append(response.restoring_force)
    assert_same_series(force, series[0::3], 'base shear f_d')
    assert_same_series(drift, series[1::3], 'drift')
    assert_same_series(fk, series[2::3], 'restoring force')
    assert_same_state(structure.kernel_state(), state)
    assert (structure.yielded_steps > 0) == nonlinear
    assert math.isfinite(force[-1])


def test_a_kernel_names_the_field_it_misses() -> None:
    state = VelocityFusion(DT).kernel_state()
    with pytest.raises(AttributeError, match='VelocityFusionKernelState has no field previous_displacement'):
        _kernels.sdof_run(state, [0.0], [0.0])
