"""Tracking criteria of the real-time hybrid simulation benchmark (Silva et al. 2020), on the table acceleration.

The benchmark control problem of Silva, Dyke et al. ("Benchmark control problem for real-time hybrid simulation",
Mechanical Systems and Signal Processing 135, 2020) scores a transfer system's tracking by, among others:

- **J1**, the time delay of the measured signal behind the reference, from the peak of their cross-correlation
  (here refined between samples by a parabola through the peak and its neighbours);
- **J2**, the normalised RMS error ``100 rms(y - r) / rms(r)`` [%];
- **J3**, the normalised peak error ``100 max|y - r| / max|r|`` [%].

Here on the table acceleration against the reference acceleration (the signals S_t and S_f compare), so a
controller's timing and its error are told apart: a pure delay of ``tau`` costs J2 but shows as J1 = tau.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from metrics.scores import _as_pair

#: The largest delay J1 looks for, either way [s].
MAX_LAG_S = 0.2


@dataclass(frozen=True)
class TrackingCriteria:
    """J1 [ms] (positive: the measured signal lags), J2 and J3 [%]."""

    delay_ms: float
    rms_error_pct: float
    peak_error_pct: float


def tracking_criteria(reference: ArrayLike, measured: ArrayLike, dt: float,
                      max_lag_s: float = MAX_LAG_S) -> TrackingCriteria:
    """J1, J2, J3 of ``measured`` against ``reference`` (equal lengths, sampled every ``dt`` s).

    Notes
    -----
    J1 is the lag ``k`` maximising ``sum_t y[t + k] r[t]`` for ``|k| <= max_lag_s / dt`` (by FFT, zero-padded: no
    wrap-around), refined to ``k + (c[k-1] - c[k+1]) / (2 (c[k-1] - 2 c[k] + c[k+1]))``.
    """
    r, y = _as_pair(reference, measured)
    n = r.size
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    corr = np.fft.irfft(np.fft.rfft(y, nfft) * np.conj(np.fft.rfft(r, nfft)), nfft)
    max_lag = max(1, min(int(round(max_lag_s / dt)), n - 1))
    lags = np.arange(-max_lag, max_lag + 1)
    c = corr[lags % nfft]
    i = int(np.argmax(c))
    shift = 0.0
    if 0 < i < c.size - 1:
        den = c[i - 1] - 2.0 * c[i] + c[i + 1]
        if den != 0.0:
            shift = 0.5 * (c[i - 1] - c[i + 1]) / den
    delay = (lags[i] + shift) * dt
    err = y - r
    rms_r = float(np.sqrt(np.mean(r ** 2)))
    peak_r = float(np.max(np.abs(r)))
    j2 = 100.0 * float(np.sqrt(np.mean(err ** 2))) / rms_r if rms_r > 0.0 else float('nan')
    j3 = 100.0 * float(np.max(np.abs(err))) / peak_r if peak_r > 0.0 else float('nan')
    return TrackingCriteria(delay_ms=1e3 * delay, rms_error_pct=j2, peak_error_pct=j3)
