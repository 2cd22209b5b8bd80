"""SDOF structure, exact-hold integrator and Eq. 6 velocity fusion."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from numerical_structure.integrator import HoldIntegrator
from numerical_structure.sdof import SDOFStructure, StructureParameters
from numerical_structure.springs import TrilinearParameters
from numerical_structure.velocity import VelocityFusion

pytestmark = pytest.mark.unit

DT = 0.001


def table_motion(n: int, amp: float = 0.05, f: float = 1.7) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(1, n + 1) * DT
    env = np.minimum(1.0, t / 2.0) ** 2
    return amp * env * np.sin(2 * np.pi * f * t), t


def test_linear_sdof_matches_lsim():
    p = StructureParameters()
    n = 6000
    y0, t = table_motion(n)
    v0 = np.gradient(y0, DT)
    s = SDOFStructure(p, DT)
    drift = np.array([s.step(a, b).drift for a, b in zip(y0, v0)])
    # m1 y1'' + c1 y1' + k1 y1 = c1 y0' + k1 y0  ->  y1 = (c1 s + k1)/(m1 s^2 + c1 s + k1) y0
    sys = signal.lti([p.c1, p.k1], [p.m1, p.c1, p.k1])
    tt = np.concatenate([[0.0], t])
    _, y1, _ = signal.lsim(sys, np.concatenate([[0.0], y0]), tt, interp=True)
    ref = y1[1:] - y0
    np.testing.assert_allclose(drift, ref, atol=2e-3 * np.max(np.abs(ref)))


def test_integrator_linear_step_is_exact():
    # x' = -x + u with u = 1 held: x(t) = 1 - exp(-t)
    integ = HoldIntegrator([[-1.0]], [[1.0]], 0.1)
    for _ in range(10):
        integ.step((1.0,))
    assert integ.x[0] == pytest.approx(1.0 - np.exp(-1.0), rel=1e-12)


def run_yielding(substeps: int) -> np.ndarray:
    p = StructureParameters(nonlinear=True)
    y0, _ = table_motion(8000, amp=0.15, f=1.5)
    v0 = np.gradient(y0, DT)
    s = SDOFStructure(p, DT, substeps=substeps)
    return np.array([s.step(a, b).drift for a, b in zip(y0, v0)])


def test_substep_convergence_when_yielding():
    """Halving the sub-step changes the drift by ever less: 10 sub-steps are converged to < 0.5 %."""
    d = {n: run_yielding(n) for n in (1, 5, 10, 40)}
    ref = d[40]
    scale = np.max(np.abs(ref))
    errs = [np.max(np.abs(d[n] - ref)) / scale for n in (1, 5, 10)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 5e-3
    assert scale > TrilinearParameters().delta12       # the case does yield


def _substepped_reference(integ: HoldIntegrator, spring, x, u_start, u_end, a, b, e, c, d):
    """One yielding step the direct way: ``substeps`` ZOH sub-steps of the state with numpy, q after each."""
    n = integ.substeps
    sysd = signal.cont2discrete((a, np.column_stack([b, e]), np.eye(len(x)), 0.0), integ.dt / n, method='zoh')
    ads, bds = sysd[0], sysd[1]
    u_start, u_end = np.asarray(u_start), np.asarray(u_end)
    q = spring.excess()
    for i in range(n):
        u_mid = u_start + (i + 0.5) / n * (u_end - u_start)
        x = ads @ x + bds @ np.append(u_mid, q)
        spring.update(float(c @ x + d @ (u_start + (i + 1.0) / n * (u_end - u_start))))
        q = spring.excess()
    return x


@pytest.mark.parametrize('ramp', [False, True], ids=['held', 'ramped'])
def test_composed_substeps_equal_stepping_the_state(ramp):
    """The precomputed composition of the sub-steps equals sub-stepping the state one by one (to rounding)."""
    p = StructureParameters(nonlinear=True)
    m1, c1, k1 = p.m1, p.c1, p.k1
    a = np.array([[0.0, 1.0], [-k1 / m1, -c1 / m1]])
    b = np.array([[0.0, 0.0], [k1 / m1, c1 / m1]])
    e, c, d = np.array([0.0, -1.0 / m1]), np.array([1.0, 0.0]), np.array([-1.0, 0.0])
    integ = HoldIntegrator(a, b, DT, spring=p.make_spring(), e=e, c_delta=c, d_delta=d)
    ref_spring = p.make_spring()
    y0, _ = table_motion(6000, amp=0.15, f=1.5)
    v0 = np.gradient(y0, DT)
    x_ref = np.zeros(2)
    prev = (0.0, 0.0)
    yielded = 0
    for u in zip(y0, v0):
        before = integ.yielded_steps
        x = integ.step(u, prev if ramp else None)
        if integ.yielded_steps > before:
            yielded += 1
            x_ref = _substepped_reference(integ, ref_spring, x_ref, prev if ramp else u, u, a, b, e, c, d)
        else:
            x_ref = np.asarray(x, dtype=float)         # an elastic step is the exact full step in both
            ref_spring.update(float(c @ x_ref + d @ np.asarray(u)))
        np.testing.assert_allclose(x, x_ref, rtol=1e-9, atol=1e-12)
        prev = u
    assert yielded > 500                                # the case yields often


def test_hysteretic_sdof_dissipates_energy():
    p = StructureParameters(nonlinear=True)
    y0, _ = table_motion(8000, amp=0.15, f=1.5)
    v0 = np.gradient(y0, DT)
    s = SDOFStructure(p, DT)
    out = [s.step(a, b) for a, b in zip(y0, v0)]
    drift = np.array([o.drift for o in out])
    fk = np.array([o.restoring_force for o in out])
    assert s.yielded_steps > 0
    # hysteretic work (area of the loops) over the run, minus the elastic energy left at the end
    work = np.sum(0.5 * (fk[1:] + fk[:-1]) * np.diff(drift))
    stored = 0.5 * fk[-1] ** 2 / p.k1
    assert work - stored > 0.0


@pytest.mark.parametrize('freq', [0.5, 2.0, 5.0, 15.0], ids=lambda f: f'{f}Hz')
def test_velocity_fusion_recovers_sine_velocity(freq):
    n = 20000
    t = np.arange(1, n + 1) * DT
    y = 0.01 * np.sin(2 * np.pi * freq * t)
    v = 0.01 * 2 * np.pi * freq * np.cos(2 * np.pi * freq * t)
    # step-mean acceleration, the table_plant sensor convention
    v_all = np.concatenate([[0.01 * 2 * np.pi * freq], v])
    a = np.diff(v_all) / DT
    fusion = VelocityFusion(DT, 1.0)
    fusion.reset(0.0, v_all[0])
    est = np.array([fusion.update(yi, ai) for yi, ai in zip(y, a)])
    tail = slice(n // 2, None)
    err = np.max(np.abs(est[tail] - v[tail])) / np.max(np.abs(v))
    assert err < 0.01


def test_velocity_fusion_rejects_bad_switching_frequency():
    with pytest.raises(ValueError, match='switching frequency'):
        VelocityFusion(DT, 600.0)


@pytest.mark.unit
def test_the_cores_dot_adds_in_order_on_every_interpreter():
    """The compiled loop adds one product after another from 0.0; the cores' dot must too, whatever ``sum()``
    does (Python 3.12 made it compensated): 1e16 + 1 - 1e16 is 0.0 in order, 1.0 compensated."""
    import random
    from numerical_structure.integrator import dot, ordered_dot
    assert ordered_dot([1e16, 1.0, -1e16], [1.0, 1.0, 1.0]) == 0.0
    assert dot([1e16, 1.0, -1e16], [1.0, 1.0, 1.0]) == 0.0
    r = random.Random(1)
    for _ in range(2000):
        n = r.randint(3, 12)
        a, b = [r.uniform(-1, 1) for _ in range(n)], [r.uniform(-1, 1) for _ in range(n)]
        s = 0.0
        for x, y in zip(a, b):
            s += x * y
        assert dot(a, b) == ordered_dot(a, b) == s


@pytest.mark.unit
def test_the_sdof_is_driven_by_the_tables_displacement_and_velocity_not_its_acceleration() -> None:
    """Eq. 5-6: m1 y1'' + fd = 0 with fd = c1 (y1' - y0') + fk(y1 - y0): the table's acceleration reaches the
    structure only through the fused velocity (docs/fidelity.md said otherwise)."""
    from numerical_structure.sdof import SDOFStructure, StructureParameters
    rng = np.random.default_rng(3)
    motion = np.cumsum(rng.normal(size=(500, 2)) * 1e-4, axis=0)
    a, b = (SDOFStructure(StructureParameters(), 1e-3) for _ in range(2))
    for (d, v), acc in zip(motion, rng.normal(size=500) * 5.0):
        x, y = a.step(d, v, acc), b.step(d, v, -3.0 * acc)
        assert (x.force, x.drift, x.restoring_force) == (y.force, y.drift, y.restoring_force)
