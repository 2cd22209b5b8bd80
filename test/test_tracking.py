"""The RTHS benchmark's tracking criteria J1-J3 (metrics.tracking) against signals whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from metrics.errors import SignalMismatchError
from metrics.tracking import tracking_criteria

pytestmark = pytest.mark.unit

DT = 0.001
T = np.arange(20_000) * DT
SIGNAL = np.sin(2 * np.pi * 1.3 * T) + 0.4 * np.sin(2 * np.pi * 4.1 * T + 0.3)


@pytest.mark.parametrize('delay_ms', [0.0, 4.0, 7.5, -3.0], ids=['none', '4-ms', 'between-samples', 'leads'])
def test_j1_is_the_delay_of_a_delayed_copy(delay_ms: float) -> None:
    tau = delay_ms * 1e-3
    delayed = np.sin(2 * np.pi * 1.3 * (T - tau)) + 0.4 * np.sin(2 * np.pi * 4.1 * (T - tau) + 0.3)
    j = tracking_criteria(SIGNAL, delayed, DT)
    assert j.delay_ms == pytest.approx(delay_ms, abs=0.1)


def test_j2_and_j3_of_a_scaled_copy_are_its_relative_error() -> None:
    j = tracking_criteria(SIGNAL, 0.9 * SIGNAL, DT)
    assert j.delay_ms == pytest.approx(0.0, abs=1e-9)
    assert j.rms_error_pct == pytest.approx(10.0, rel=1e-12)
    assert j.peak_error_pct == pytest.approx(10.0, rel=1e-12)


def test_a_perfect_copy_scores_zero_error() -> None:
    j = tracking_criteria(SIGNAL, SIGNAL, DT)
    assert (j.delay_ms, j.rms_error_pct, j.peak_error_pct) == (0.0, 0.0, 0.0)


def test_signals_of_different_lengths_are_refused() -> None:
    with pytest.raises(SignalMismatchError, match='reference has 20000 samples but response has 10'):
        tracking_criteria(SIGNAL, SIGNAL[:10], DT)
