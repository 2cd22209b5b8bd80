"""table_plant's compiled steps (``*_kernel.h``) against its Python cores, every output and every state variable
bit for bit (a change to one side fails here first; test_compiled_loop.py compares the whole loop)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from kernel_states import assert_same_series, assert_same_state
from numerical_structure.sdof import StructureParameters
from table_plant import _kernels
from table_plant.errors import StrokeLimitError
from table_plant.models import TableParameters, TablePlant
from table_plant.noise import SensorNoise
from table_plant.safety import SafetyMonitor, SafetySettings

pytestmark = pytest.mark.unit

DT = 0.001
STEPS = 3000

PLANTS = {
    'bare-equivalent': dict(table=TableParameters()),
    'bare-inner-loop-friction': dict(table=TableParameters(fidelity='inner-loop', friction=20.0)),
    'bare-no-delay-noise': dict(table=TableParameters(delay=0.0), noise=SensorNoise(1e-5, 0.027, seed=7)),
    'mounted-eq-11-sdof': dict(table=TableParameters(), structure=StructureParameters(nonlinear=True)),
    'mounted-eq-11-sdof-1-substep': dict(table=TableParameters(), structure=StructureParameters(nonlinear=True),
                                         substeps=1),
    'mounted-eq-11-sdof-80-substeps': dict(table=TableParameters(), structure=StructureParameters(nonlinear=True),
                                           substeps=80),
    'mounted-linear-sdof-inner-loop': dict(table=TableParameters(fidelity='inner-loop'),
                                           structure=StructureParameters(nonlinear=False)),
}


def _commands(amplitude: float) -> tuple[list[float], list[float]]:
    t = np.arange(STEPS) * DT
    command = amplitude * (np.sin(2 * np.pi * 1.1 * t) + 0.2 * np.sin(2 * np.pi * 9.0 * t))
    disturbance = 0.002 * np.sin(2 * np.pi * 3.0 * t)
    return command.tolist(), disturbance.tolist()


@pytest.mark.parametrize('name', PLANTS)
def test_plant_kernel_equals_the_plant(name: str) -> None:
    kernel_plant, plant = TablePlant(**PLANTS[name]), TablePlant(**PLANTS[name])
    commands, disturbances = _commands(0.1)
    noise_d, noise_a = kernel_plant.kernel_noise(STEPS)
    if not noise_d:
        noise_d = noise_a = [0.0] * STEPS
    done, series, state = _kernels.plant_run(kernel_plant.kernel_state(), commands, disturbances, noise_d, noise_a)
    assert done == STEPS
    out = [plant.step(c, d) for c, d in zip(commands, disturbances)]
    for i, field in enumerate(('displacement', 'acceleration', 'drift', 'restoring_force')):
        assert_same_series([getattr(o, field) for o in out], series[i::4], field)
    assert_same_state(plant.kernel_state(), state)
    if 'eq-11' in name:
        assert plant.yielded_steps > 0


def test_plant_kernel_stops_at_the_stroke_where_the_plant_raises() -> None:
    kernel_plant, plant = TablePlant(TableParameters(), stroke=0.05), TablePlant(TableParameters(), stroke=0.05)
    commands, disturbances = _commands(0.1)
    zeros = [0.0] * STEPS
    done, series, state = _kernels.plant_run(kernel_plant.kernel_state(), commands, disturbances, zeros, zeros)
    with pytest.raises(StrokeLimitError):
        for k, (c, d) in enumerate(zip(commands, disturbances)):
            plant.step(c, d)
    assert 0 < done == k < STEPS
    assert len(series) == 4 * done
    assert_same_state(plant.kernel_state(), state)


def test_a_carried_structure_has_no_plant_kernel() -> None:
    from numerical_structure.sdof import SDOFStructure
    plant = TablePlant(TableParameters(), structure=SDOFStructure(StructureParameters(), DT))
    assert plant.kernel_state() is None


def _signals(scale: float = 1.0) -> tuple[list[float], list[float]]:
    """Per step (command, disturbance, feedback, sigma) and (displacement, acceleration), inside the defaults."""
    t = np.arange(STEPS) * DT
    command = 0.05 * np.sin(2 * np.pi * 1.0 * t)
    inputs = np.column_stack([command, 0.003 * np.sin(7 * t), 0.004 * np.cos(5 * t), 0.5 * np.sin(11 * t)])
    outputs = np.column_stack([0.98 * command + 1e-5 * np.cos(3 * t), -0.05 * (2 * np.pi) ** 2 * np.sin(2 * np.pi * t)])
    return (scale * inputs).ravel().tolist(), (scale * outputs).ravel().tolist()


@pytest.mark.parametrize('leave', [None, ('inputs', 2, 0.4), ('outputs', 1, 30.0), ('outputs', 0, math.nan)],
                         ids=['inside', 'feedback-beyond-its-limit', 'acceleration-beyond-its-limit',
                              'displacement-not-finite'])
def test_monitor_kernel_is_the_monitor_fast_path(leave) -> None:
    settings = SafetySettings()
    kernel_monitor, monitor = SafetyMonitor(settings, DT), SafetyMonitor(settings, DT)
    inputs, outputs = _signals()
    at = 2000
    if leave is not None:
        which, index, value = leave
        (inputs if which == 'inputs' else outputs)[(4 if which == 'inputs' else 2) * at + index] = value
    done, velocities, state = _kernels.monitor_run(kernel_monitor.kernel_state(), inputs, outputs)
    python_velocities = []
    k = 0
    for k in range(STEPS):
        x, y = inputs[4 * k:4 * k + 4], outputs[2 * k:2 * k + 2]
        if monitor.check_inputs(k, x[0], x[1], x[2], x[3]) is not None or monitor.indications:
            break
        if monitor.check_outputs(k, y[0], y[1]) is not None or monitor.indications:
            break
        python_velocities.append(monitor.velocity)
    else:
        k = STEPS
    assert done == k == (STEPS if leave is None else at)
    assert_same_series(python_velocities, velocities, 'velocity')
    if leave is None:
        assert_same_state(monitor.kernel_state(), state)


def test_a_growth_detector_has_no_monitor_kernel() -> None:
    settings = replace(SafetySettings(), growth_factor=4.0)
    assert SafetyMonitor(settings, DT).kernel_state() is None
