"""Linear model (Eq. 13), feed-forward (Eq. 15), nonlinear-signal feedback and the controller core."""

from __future__ import annotations

import numpy as np
import pytest

from nsbc_controller.controller import SignalBasedController
from nsbc_controller.errors import ModelParameterError
from nsbc_controller.feedback import nonlinear_signal_feedback
from nsbc_controller.feedforward import prepare_feedforward
from nsbc_controller.filters import DiscreteFilter
from nsbc_controller.linear_model import DiscreteAccelerationModel, PhysicalModel
from ground_motion.records import synthetic_motion
from nsbc_controller.settings import ControllerSettings

pytestmark = pytest.mark.unit

DT = 0.001


@pytest.fixture(scope='module')
def model() -> DiscreteAccelerationModel:
    return DiscreteAccelerationModel.from_physical(PhysicalModel(), DT)


def test_bare_table_model_is_eq16():
    num, den = PhysicalModel(m1=0.0, c1=0.0, k1=0.0).displacement_tf()
    np.testing.assert_allclose(num / den[0], [1566.9], rtol=1e-4)
    np.testing.assert_allclose(den / den[0], [1.0, 99.0, 1566.9], rtol=1e-4)


def test_eq13_has_structure_resonance_and_antiresonance():
    p = PhysicalModel()
    num, den = p.displacement_tf()
    zeros = np.roots(num)
    assert np.abs(zeros[0]) / (2 * np.pi) == pytest.approx(2.17, abs=0.01)   # N1 = m1 s^2 + c1 s + k1
    assert np.all(np.real(np.roots(den)) < 0)


def test_discrete_model_matches_continuous_in_band(model):
    f = np.linspace(0.1, 20.0, 200)
    ratio = model.response(f) / model.continuous_response(f)
    np.testing.assert_allclose(np.abs(ratio), 1.0, atol=2e-3)
    assert np.max(np.abs(np.angle(ratio))) < 2e-3


def test_feedforward_inverts_the_model_in_band(model):
    """G0a . K_r = 1: the model driven by the feed-forward reproduces the reference."""
    ref = synthetic_motion(duration=20.0, dt=DT).acceleration
    u = prepare_feedforward(ref, model, advance_steps=0)
    flt = DiscreteFilter(model.b, model.a)
    a = np.array([flt.step(x) for x in u])
    rel = np.sqrt(np.sum((a - ref) ** 2) / np.sum(ref**2))
    assert rel < 5e-3


def test_feedforward_is_advanced_by_the_delay_and_starts_at_rest(model):
    ref = synthetic_motion(duration=30.0, dt=DT).acceleration
    u0 = prepare_feedforward(ref, model, 0)
    u4 = prepare_feedforward(ref, model, 4)
    assert u0[0] == pytest.approx(0.0, abs=1e-12) and u4[0] == pytest.approx(0.0, abs=1e-12)
    # equal once the start corrections (different for the two) have decayed
    np.testing.assert_allclose(u4[:-4][15000:], u0[4:][15000:], atol=1e-3 * np.max(np.abs(u0)))


def test_k_sigma_is_stable_and_inverts_the_model_in_band(model):
    k = nonlinear_signal_feedback(model)
    assert k.is_stable()
    f = np.array([0.5, 1.0, 2.0, 5.0, 10.0])
    zi = np.exp(-2j * np.pi * f * DT)
    from numpy.polynomial import polynomial as P
    ks = P.polyval(zi, k.b) / P.polyval(zi, k.a)
    np.testing.assert_allclose(np.abs(ks * model.response(f)), 1.0, atol=0.05)   # |F_sigma| ~ 1 in band


def _run_loop(model, settings, nonlinear_signal, reference):
    """Controller against a plant that is the exact discrete model plus an additive nonlinear signal."""
    ctrl = SignalBasedController(reference, model, settings)
    plant = DiscreteFilter(model.b, model.a)
    pending = ctrl.initial_commands()
    line = [0.0] * ctrl.model_delay_steps
    out = np.zeros(reference.size)
    for k in range(reference.size):
        line.append(pending.pop(0))
        acc = plant.step(line.pop(0)) + nonlinear_signal[k]
        out[k] = acc
        pending.append(ctrl.update(k, acc).command)
    return out


def test_exact_model_ibc_reproduces_reference(model):
    ref = synthetic_motion(duration=20.0, dt=DT).acceleration
    out = _run_loop(model, ControllerSettings(kind='ibc'), np.zeros(ref.size), ref)
    assert np.sqrt(np.sum((out - ref) ** 2) / np.sum(ref**2)) < 5e-3


@pytest.mark.parametrize('band,ratio', [((0.2, 20.0), 0.15), ((0.01, 200.0), 0.02)],
                         ids=['paper-band', 'wide-band'])
def test_nsbc_cancels_a_nonlinear_signal_that_ibc_leaves(model, band, ratio):
    """Exact model, no model-delay error: NSBC removes an in-band disturbance of the output.

    What remains is (1 - F_sigma z^-1) sigma: the band-pass's phase near its corners and the one-step hop;
    with a wide band the cancellation is nearly exact.
    """
    ref = synthetic_motion(duration=20.0, dt=DT).acceleration
    t = np.arange(ref.size) * DT
    n = 1.0 * np.sin(2 * np.pi * 1.3 * t) * np.minimum(1.0, t / 3.0)
    err = {}
    for kind in ('ibc', 'nsbc'):
        settings = ControllerSettings(kind=kind, model_delay=0.0, feedback_band_hz=band)
        out = _run_loop(model, settings, n, ref)
        err[kind] = np.sqrt(np.sum((out - ref) ** 2) / np.sum(ref**2))
    assert err['ibc'] > 0.3
    assert err['nsbc'] < ratio * err['ibc']


def test_ibc_is_nsbc_without_feedback(model):
    ref = synthetic_motion(duration=5.0, dt=DT).acceleration
    ibc = SignalBasedController(ref, model, ControllerSettings(kind='ibc'))
    nsbc = SignalBasedController(ref, model, ControllerSettings(kind='nsbc'))
    nsbc._k_sigma = None                      # K_sigma = 0
    for k in range(0, 2000):
        a = 0.1 * np.sin(k * 0.01)
        assert ibc.update(k, a).command == nsbc.update(k, a).command


@pytest.mark.parametrize('num,den,match', [
    ([1.0, 0.0], [1.0, 1.0], 'relative degree'),
    ([1.0], [1.0, -1.0, 1.0], 'not stable'),
], ids=['biproper', 'unstable'])
def test_bad_models_raise(num, den, match):
    with pytest.raises(ModelParameterError, match=match):
        DiscreteAccelerationModel(num, den, DT)


def test_bad_feedback_band_raises(model):
    with pytest.raises(ModelParameterError, match='Nyquist'):
        nonlinear_signal_feedback(model, (0.2, 600.0))


def test_error_feedback_reduces_the_error_of_ibc(model):
    """K_e (Eq. 8, 10) acting on e'' = r'' - y0'' lowers the error an unmodelled signal leaves under IBC."""
    ref = synthetic_motion(duration=20.0, dt=DT).acceleration
    t = np.arange(ref.size) * DT
    n = 1.0 * np.sin(2 * np.pi * 1.3 * t) * np.minimum(1.0, t / 3.0)
    errs = []
    for gain in (0.0, 0.5):
        out = _run_loop(model, ControllerSettings(kind='ibc', error_gain=gain), n, ref)
        errs.append(np.sqrt(np.sum((out - ref) ** 2) / np.sum(ref**2)))
    assert errs[1] < 0.8 * errs[0]
