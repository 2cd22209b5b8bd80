"""Comparing a core's kernel state with what its compiled step hands back, every field bit for bit."""

from __future__ import annotations

import dataclasses
import math

import numpy as np


def _bits(value: object) -> object:
    return float(value).hex() if isinstance(value, float) else value


def assert_same_state(expected: object, actual: object, path: str = 'state') -> None:
    """``expected``: a core's ``kernel_state()`` (a dataclass, nested) or a value of one; ``actual``: the kernel's
    state (a dict of the same fields, nested). Floats are compared by their bits (``float.hex``), so 0.0 and -0.0
    differ and a NaN equals only a NaN of the same bits; the field names must be the same on both sides."""
    if dataclasses.is_dataclass(expected):
        names = [f.name for f in dataclasses.fields(expected)]
        assert isinstance(actual, dict), f'{path}: the kernel gave {type(actual).__name__}, not a state'
        assert sorted(actual) == sorted(names), f'{path}: fields {sorted(actual)} != {sorted(names)}'
        for name in names:
            assert_same_state(getattr(expected, name), actual[name], f'{path}.{name}')
    elif isinstance(expected, (tuple, list)):
        assert isinstance(actual, (tuple, list)) and len(actual) == len(expected), (
            f'{path}: {len(actual)} values, expected {len(expected)}')
        for i, (e, a) in enumerate(zip(expected, actual)):
            assert_same_state(e, a, f'{path}[{i}]')
    elif isinstance(expected, float) or isinstance(actual, float):
        e, a = float(expected), float(actual)
        assert e.hex() == a.hex() or (math.isnan(e) and math.isnan(a)), f'{path}: {a!r} != {e!r}'
    else:
        assert type(expected) is type(actual) and expected == actual, f'{path}: {actual!r} != {expected!r}'


def assert_same_series(expected: list[float], actual: tuple[float, ...], what: str) -> None:
    """Two series bit for bit, naming the first step that differs."""
    assert len(actual) == len(expected), f'{what}: {len(actual)} values, expected {len(expected)}'
    for k, (e, a) in enumerate(zip(expected, actual)):
        assert _bits(float(e)) == _bits(float(a)), f'{what} differs first at step {k}: {a!r} != {e!r}'


def plant_response(plant, command: np.ndarray) -> dict[str, np.ndarray]:
    """``plant`` (a ``table_plant.models.TablePlant`` with a compiled form) driven by ``command`` with no
    disturbance, by its compiled step: the same numbers as ``plant.step`` (bit for bit, test_plant_kernels.py) in a
    fraction of the time. Returns its ``displacement``, ``acceleration``, ``drift`` and ``restoring_force``."""
    from table_plant import _kernels
    state = plant.kernel_state()
    assert state is not None, 'this plant has no compiled form'
    n = int(np.size(command))
    noise_d, noise_a = plant.kernel_noise(n)
    if not noise_d:
        noise_d = noise_a = [0.0] * n
    done, series, _ = _kernels.plant_run(state, np.asarray(command, float).tolist(), [0.0] * n, noise_d, noise_a)
    assert done == n, f'the plant stopped at step {done} of {n}'
    return {field: np.asarray(series[i::4])
            for i, field in enumerate(('displacement', 'acceleration', 'drift', 'restoring_force'))}
