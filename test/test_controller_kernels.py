"""nsbc_controller's compiled steps (``*_kernel.h``) against its Python cores, every output and every state
variable bit for bit (a change to one side fails here first; test_compiled_loop.py compares the whole loop)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from kernel_states import assert_same_series, assert_same_state
from nsbc_controller import _kernels
from nsbc_controller.controller import SignalBasedController
from nsbc_controller.filters import DiscreteFilter
from nsbc_controller.linear_model import DiscreteAccelerationModel, PhysicalModel
from ground_motion.records import synthetic_motion
from nsbc_controller.settings import ControllerSettings

pytestmark = pytest.mark.unit

DT = 0.001

FILTERS = {
    'gain': ([0.7], [1.0]),
    'first-order': ([0.1, 0.1], [1.0, -0.8]),
    'fourth-order-unnormalised': ([0.02, 0.01, -0.03, 0.005, 0.001], [2.0, -1.9, 0.8, -0.1, 0.01]),
}


@pytest.mark.parametrize('name', FILTERS)
def test_filter_kernel_equals_the_filter(name: str) -> None:
    f = DiscreteFilter(*FILTERS[name])
    x = np.random.default_rng(5).standard_normal(2000).tolist()
    series, state = _kernels.filter_run(f.kernel_state(), x)
    assert_same_series([f.step(v) for v in x], series, 'output')
    assert_same_state(f.kernel_state(), state)


SETTINGS = {
    'nsbc': ControllerSettings(kind='nsbc'),
    'ibc': ControllerSettings(kind='ibc'),
    'nsbc-error-feedback': replace(ControllerSettings(kind='nsbc'), error_gain=0.3),
}


@pytest.mark.parametrize('name', SETTINGS)
def test_controller_kernel_equals_the_controller(name: str) -> None:
    model = DiscreteAccelerationModel.from_physical(PhysicalModel(), DT)
    reference = synthetic_motion(duration=4.0).acceleration
    controller = SignalBasedController(reference, model, SETTINGS[name])
    # a measured acceleration that is the reference with a lag, an error and noise: sigma'' and e'' are not zero
    rng = np.random.default_rng(11)
    measured = (0.93 * np.roll(reference, 3) + 0.05 * rng.standard_normal(reference.size)).tolist()
    series, state = _kernels.controller_run(controller.kernel_state(), measured)
    parts = [controller.update(k, a) for k, a in enumerate(measured)]
    for i, field in enumerate(('command', 'feedforward', 'feedback', 'nonlinear_signal', 'model_acceleration')):
        assert_same_series([getattr(p, field) for p in parts], series[i::5], field)
    assert_same_state(controller.kernel_state(), state)
    if name != 'ibc':
        assert any(p.feedback != 0.0 for p in parts)


def test_a_transport_of_two_steps_has_no_kernel() -> None:
    model = DiscreteAccelerationModel.from_physical(PhysicalModel(), DT)
    controller = SignalBasedController(np.zeros(10), model, replace(ControllerSettings(), transport_steps=2))
    assert controller.kernel_state() is None


@pytest.mark.parametrize('field, value, message', [
    ('z', (0.0, 0.0), 'field z has 2 values, expected 1'),
    ('b', (), 'at least one coefficient'),
], ids=['state-of-the-wrong-length', 'no-coefficient'])
def test_a_filter_kernel_refuses_a_malformed_state(field: str, value: tuple, message: str) -> None:
    state = replace(DiscreteFilter([0.1, 0.1], [1.0, -0.8]).kernel_state(), **{field: value})
    with pytest.raises(ValueError, match=message):
        _kernels.filter_run(state, [1.0])
