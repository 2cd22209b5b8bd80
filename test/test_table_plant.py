"""Table plant: equivalent loop against scipy, mounted structure against Eq. 4, delay, noise, stroke."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from kernel_states import plant_response
from nsbc_controller.linear_model import PhysicalModel
from numerical_structure.sdof import StructureParameters
from table_plant.errors import StrokeLimitError, TableParameterError
from table_plant.models import TableParameters, TablePlant
from table_plant.noise import SensorNoise

pytestmark = pytest.mark.unit

DT = 0.001


def command(n: int) -> np.ndarray:
    rng = np.random.default_rng(7)
    b, a = signal.butter(4, 20.0, fs=1000.0)
    return 0.01 * signal.lfilter(b, a, rng.standard_normal(n))


def zoh_response(num, den, u, delay_steps):
    a, b, c, d = signal.tf2ss(num, den)
    ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, d), DT, method='zoh')
    w = np.concatenate([np.zeros(delay_steps), u])[: u.size]
    _, y, _ = signal.dlsim((ad, bd, cd, dd, DT), w)
    return np.ravel(y)


def test_equivalent_table_is_eq16_with_4ms_delay():
    u = command(3000)
    plant = TablePlant(TableParameters(), DT)
    y = np.array([plant.step(x).displacement for x in u])
    # scipy's ZOH output is the sample at the step start; the plant reports the end of the step
    t = TableParameters()
    ref = zoh_response([t.k0 / t.m0], [1.0, t.c0 / t.m0, t.k0 / t.m0], u, 4)
    assert t.k0 / t.m0 == pytest.approx(1567.0, rel=1e-4)      # Eq. 16: 1567 / (s^2 + 98.96 s + 1567)
    assert t.c0 / t.m0 == pytest.approx(98.96, rel=1e-3)
    np.testing.assert_allclose(y[:-1], ref[1:], atol=1e-6 * np.max(np.abs(ref)))


def test_mounted_table_is_eq4():
    u = command(3000)
    s = StructureParameters()
    plant = TablePlant(TableParameters(delay=0.0), DT, structure=s)
    y = np.array([plant.step(x).displacement for x in u])
    num, den = PhysicalModel(m1=s.m1, c1=s.c1, k1=s.k1).displacement_tf()
    ref = zoh_response(num, den, u, 0)
    np.testing.assert_allclose(y[:-1], ref[1:], atol=1e-6 * np.max(np.abs(ref)))


def test_acceleration_is_step_mean():
    plant = TablePlant(TableParameters(delay=0.0), DT)
    outs = [plant.step(x) for x in command(500)]
    v = np.concatenate([[0.0], [o.velocity for o in outs]])
    np.testing.assert_allclose([o.acceleration for o in outs], np.diff(v) / DT, rtol=1e-12, atol=1e-12)


def test_noise_is_seeded_and_has_requested_std():
    noise = SensorNoise(displacement_std=1e-5, acceleration_std=0.02, seed=4)
    a = TablePlant(TableParameters(), DT, noise=noise)
    b = TablePlant(TableParameters(), DT, noise=noise)
    ea = np.array([(o.acceleration - o.true_acceleration) for o in (a.step(0.0) for _ in range(20000))])
    eb = np.array([(o.acceleration - o.true_acceleration) for o in (b.step(0.0) for _ in range(20000))])
    np.testing.assert_array_equal(ea, eb)
    assert np.std(ea) == pytest.approx(0.02, rel=0.03)


def test_stroke_limit_raises_with_step_and_value():
    plant = TablePlant(TableParameters(delay=0.0), DT, stroke=0.01)
    with pytest.raises(StrokeLimitError, match='exceeds the stroke limit'):
        for _ in range(2000):
            plant.step(0.05)


def test_inner_loop_fidelity_tracks_a_slow_command():
    plant = TablePlant(TableParameters(fidelity='inner-loop'), DT)
    t = np.arange(4000) * DT
    u = 0.01 * np.sin(2 * np.pi * 0.2 * t)
    y = np.array([plant.step(x).true_displacement for x in u])
    assert np.max(np.abs(y[2000:] - u[2000:])) < 0.1 * 0.01


@pytest.mark.parametrize('kw,match', [
    ({'m0': 0.0}, 'm0 must be > 0'),
    ({'delay': 0.0045}, 'whole number of steps'),
    ({'fidelity': 'magic'}, 'fidelity must be one of'),
], ids=['mass', 'delay', 'fidelity'])
def test_bad_table_parameters(kw, match):
    with pytest.raises(TableParameterError, match=match):
        TablePlant(TableParameters(**kw), DT)


def test_mounted_yielding_structure_converges_with_substeps():
    """The plant with the Eq. 11 structure mounted: 10 sub-steps per yielding step are converged."""
    t = np.arange(6000) * DT
    u = 0.12 * np.sin(2 * np.pi * 1.5 * t) * np.minimum(1.0, t / 2.0)
    s = StructureParameters(nonlinear=True)

    def drift(substeps):
        return plant_response(TablePlant(TableParameters(), DT, structure=s, substeps=substeps), u)['drift']

    d = {n: drift(n) for n in (1, 5, 10, 80)}
    scale = np.max(np.abs(d[80]))
    errs = [np.max(np.abs(d[n] - d[80])) / scale for n in (1, 5, 10)]
    assert scale > 0.045                                     # past the second elastic limit
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 5e-3
