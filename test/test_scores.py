"""S_t and S_f of paper Eq. 12 on signals with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from metrics.errors import SignalMismatchError
from metrics.scores import RunningScore, frequency_similarity, score, similarity, time_similarity

pytestmark = pytest.mark.unit

DT = 0.001


def chirp(n: int = 20000) -> np.ndarray:
    t = np.arange(n) * DT
    return np.sin(2 * np.pi * (0.5 + 0.2 * t) * t) * np.exp(-((t - 10) / 5) ** 2)


def test_identical_signals_score_100():
    r = chirp()
    s = score(r, r, DT)
    assert s.s_t == pytest.approx(100.0)
    assert s.s_f == pytest.approx(100.0)


@pytest.mark.parametrize('gain', [0.5, 0.9, 1.1, 2.0], ids=lambda g: f'gain{g}')
def test_scaled_response_has_analytic_scores(gain):
    r = chirp()
    # error energy (1 - g)^2 * sum r^2 in time and in amplitude spectra alike
    expected = 100.0 / (1.0 + (1.0 - gain) ** 2)
    assert time_similarity(r, gain * r) == pytest.approx(expected)
    assert frequency_similarity(r, gain * r, DT) == pytest.approx(expected)


def test_zero_response_scores_50():
    r = chirp()
    assert time_similarity(r, np.zeros_like(r)) == pytest.approx(50.0)


def test_time_shift_lowers_s_t_but_not_s_f():
    r = chirp()
    shifted = np.roll(r, 5)     # circular shift: same amplitude spectrum, different time history
    assert time_similarity(r, shifted) < 99.0
    assert frequency_similarity(r, shifted, DT) == pytest.approx(100.0)


def test_out_of_band_noise_leaves_s_f():
    r = chirp()
    t = np.arange(r.size) * DT
    y = r + 0.3 * np.sin(2 * np.pi * 100.0 * t)    # 100 Hz, outside 0.01-20 Hz
    assert frequency_similarity(r, y, DT) == pytest.approx(100.0, abs=1e-3)
    assert time_similarity(r, y) < 95.0


def test_white_noise_matches_energy_ratio():
    rng = np.random.default_rng(3)
    r = chirp()
    noise = 0.05 * rng.standard_normal(r.size)
    expected = 100.0 / (1.0 + np.sum(noise**2) / np.sum(r**2))
    assert time_similarity(r, r + noise) == pytest.approx(expected)


def test_similarity_formula():
    assert similarity(1.0, 1.0) == pytest.approx(50.0)
    assert similarity(0.0, 3.0) == pytest.approx(100.0)


@pytest.mark.parametrize('r,y,match', [
    ([1.0, 2.0], [1.0], 'samples'),
    ([], [], 'empty'),
    ([1.0, np.nan], [1.0, 1.0], 'NaN'),
    ([0.0, 0.0], [1.0, 1.0], 'no energy'),
], ids=['length', 'empty', 'nan', 'zero-reference'])
def test_bad_signals_raise(r, y, match):
    with pytest.raises(SignalMismatchError, match=match):
        time_similarity(r, y)


def test_running_score_matches_batch_and_orders_by_step():
    r = chirp(5000)
    y = 0.95 * r
    run = RunningScore(r.size, DT)
    for k in reversed(range(r.size)):          # out-of-order arrival lands in place
        run.add_reference(k, r[k])
        run.add_response(k, y[k])
    batch = score(r, y, DT)
    assert run.result().s_t == pytest.approx(batch.s_t, abs=1e-12)
    assert run.result().s_f == pytest.approx(batch.s_f, abs=1e-12)


def test_running_score_stops_at_first_gap():
    run = RunningScore(10, DT)
    for k in (0, 1, 2, 4):
        run.add_reference(k, 1.0)
        run.add_response(k, 1.0)
    assert run.complete_steps == 3


def test_running_score_with_a_gap_scores_s_t_on_the_steps_present_and_no_s_f():
    r = np.sin(np.linspace(0.0, 20.0, 2000))
    run = RunningScore(r.size, DT)
    for k in range(r.size):
        if not 500 <= k < 510:
            run.add_reference(k, r[k])
            run.add_response(k, 0.9 * r[k])
    result = run.result()
    keep = np.ones(r.size, dtype=bool)
    keep[500:510] = False
    assert result.samples == 1990
    assert result.s_t == pytest.approx(time_similarity(r[keep], 0.9 * r[keep]), abs=1e-12)
    assert np.isnan(result.s_f)
    assert run.result(500).s_f == pytest.approx(score(r[:500], 0.9 * r[:500], DT).s_f, abs=1e-12)
