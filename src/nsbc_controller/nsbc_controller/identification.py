"""System identification of the table (paper Section 4.1.1): excitation, H1 frequency response, rational fit.

The paper identifies the table with band-limited white noise (0.1-50 Hz, maximum amplitude 15 mm, repeated at
5 mm) and fits Eq. 16 (bare table, second order) and Eq. 17 (table with the steel structure, fourth order) plus
a pure delay read off the phase. This module is the pure part; ``shake-table sysid`` drives the graph with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares
from scipy.signal import butter, coherence, csd, sosfiltfilt, welch

from nsbc_controller.errors import ModelParameterError
from ground_motion.records import taper_ramp


def excitation(duration: float, dt: float = 0.001, band_hz: tuple[float, float] = (0.1, 50.0),
               amplitude: float = 0.015, seed: int = 0, taper: float = 1.0) -> NDArray[np.float64]:
    """Seeded band-limited white noise, scaled so that its largest absolute value is ``amplitude`` [m].

    White Gaussian noise through a zero-phase 4th-order Butterworth band-pass, with half-cosine tapers of
    ``taper`` seconds at both ends so the table starts and ends at rest.
    """
    lo, hi = band_hz
    if not 0.0 < lo < hi < 0.5 / dt:
        raise ModelParameterError(f'excitation band must satisfy 0 < low < high < {0.5 / dt:g} Hz, got {band_hz}')
    if not amplitude > 0.0 or not duration > 2.0 * taper:
        raise ModelParameterError('excitation needs amplitude > 0 and a duration longer than both tapers')
    n = int(round(duration / dt))
    sos = butter(4, [lo, hi], btype='bandpass', fs=1.0 / dt, output='sos')
    u = sosfiltfilt(sos, np.random.default_rng(seed).standard_normal(n))
    m = int(round(taper / dt))
    ramp = taper_ramp(m)
    u[:m] *= ramp
    u[-m:] *= ramp[::-1]
    return u * (amplitude / np.max(np.abs(u)))


@dataclass(frozen=True)
class FrequencyResponse:
    """An estimated frequency response with its coherence."""

    freqs: NDArray[np.float64]
    response: NDArray[np.complex128]
    coherence: NDArray[np.float64]


def frf_h1(u: ArrayLike, y: ArrayLike, dt: float, segment: float = 20.0) -> FrequencyResponse:
    """H1 estimate ``S_uy / S_uu`` (Welch, Hann windows of ``segment`` seconds, 50 % overlap)."""
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    nperseg = min(u.size, int(round(segment / dt)))
    f, s_uy = csd(u, y, fs=1.0 / dt, nperseg=nperseg)
    _, s_uu = welch(u, fs=1.0 / dt, nperseg=nperseg)
    _, coh = coherence(u, y, fs=1.0 / dt, nperseg=nperseg)
    ok = s_uu > 0
    return FrequencyResponse(f[ok], s_uy[ok] / s_uu[ok], coh[ok])


@dataclass(frozen=True)
class FittedModel:
    """``G(s) = num(s) / den(s) * exp(-delay s)``, den monic, descending powers of s."""

    num: NDArray[np.float64]
    den: NDArray[np.float64]
    delay: float
    fit_error: float          # RMS relative complex error over the fitted band [-]

    def response(self, freqs: ArrayLike) -> NDArray[np.complex128]:
        """Frequency response of the fitted model."""
        s = 2j * np.pi * np.asarray(freqs, dtype=float)
        return np.polyval(self.num, s) / np.polyval(self.den, s) * np.exp(-s * self.delay)


def _levy(s: np.ndarray, h: np.ndarray, w: np.ndarray, n_num: int, n_den: int, iterations: int = 20):
    """Sanathanan-Koerner iterated linear least squares for num/den (den monic)."""
    weight = np.ones_like(w)
    for _ in range(iterations):
        # h * (s^n + a_{n-1} s^{n-1} + ... + a0) = b_m s^m + ... + b0
        cols_a = [-(h * s**k) for k in range(n_den)]
        cols_b = [s**k for k in range(n_num + 1)]
        A = np.column_stack(cols_b + cols_a) * (w * weight)[:, None]
        rhs = (h * s**n_den) * w * weight
        A_ri = np.vstack([A.real, A.imag])
        rhs_ri = np.concatenate([rhs.real, rhs.imag])
        scale = np.linalg.norm(A_ri, axis=0)
        scale[scale == 0] = 1.0
        sol, *_ = np.linalg.lstsq(A_ri / scale, rhs_ri, rcond=None)
        sol /= scale
        b = sol[:n_num + 1][::-1]
        a = np.concatenate([[1.0], sol[n_num + 1:][::-1]])
        weight = 1.0 / np.maximum(np.abs(np.polyval(a, s)), 1e-12)
        weight /= weight.max()
    return b, a


def fit_transfer_function(frf: FrequencyResponse, n_den: int, n_num: int = 0,
                          band_hz: tuple[float, float] = (0.1, 50.0), max_delay: float = 0.02,
                          min_coherence: float = 0.8) -> FittedModel:
    """Fit ``num/den exp(-tau s)`` (den monic of degree ``n_den``, num of degree ``n_num``) to ``frf``.

    The delay is searched on a 0.1 ms grid with a linear (Sanathanan-Koerner) fit for each, then all
    parameters are refined by nonlinear least squares on the relative complex error; bins with coherence below
    ``min_coherence`` are left out.
    """
    if not 0 <= n_num < n_den:
        raise ModelParameterError(f'need 0 <= numerator degree < denominator degree, got {n_num}, {n_den}')
    sel = (frf.freqs >= band_hz[0]) & (frf.freqs <= band_hz[1]) & (frf.coherence >= min_coherence)
    if np.count_nonzero(sel) < 2 * (n_num + n_den + 2):
        raise ModelParameterError(f'only {np.count_nonzero(sel)} usable bins in {band_hz} Hz '
                                  f'(coherence >= {min_coherence}): excite longer or harder')
    f, h, coh = frf.freqs[sel], frf.response[sel], frf.coherence[sel]
    s = 2j * np.pi * f
    w = coh / np.abs(h)            # relative error, trusted bins first

    def rel_error(b, a, tau):
        model = np.polyval(b, s) / np.polyval(a, s) * np.exp(-s * tau)
        return model / h - 1.0

    best = None
    for tau in np.arange(0.0, max_delay + 1e-12, 1e-4):
        b, a = _levy(s, h * np.exp(s * tau), w, n_num, n_den)
        err = float(np.sqrt(np.mean(np.abs(rel_error(b, a, tau) * coh) ** 2)))
        if best is None or err < best[0]:
            best = (err, b, a, tau)
    _, b0, a0, tau0 = best

    def residual(x):
        b = x[:n_num + 1]
        a = np.concatenate([[1.0], x[n_num + 1:n_num + 1 + n_den]])
        r = rel_error(b, a, x[-1]) * np.sqrt(coh)
        return np.concatenate([r.real, r.imag])

    x0 = np.concatenate([b0, a0[1:], [tau0]])
    sol = least_squares(residual, x0, x_scale=np.maximum(np.abs(x0), 1e-6))
    b = sol.x[:n_num + 1]
    a = np.concatenate([[1.0], sol.x[n_num + 1:n_num + 1 + n_den]])
    tau = float(sol.x[-1])
    err = float(np.sqrt(np.mean(np.abs(rel_error(b, a, tau)) ** 2)))
    return FittedModel(num=b, den=a, delay=tau, fit_error=err)


def bare_table_parameters(model: FittedModel, m0: float) -> dict:
    """Equivalent table of a second-order fit ``b0 / (s^2 + a1 s + a0)`` for the mass ``m0`` (Eq. 1, 16)."""
    a1, a0 = model.den[1], model.den[2]
    return {'m0': m0, 'c0': a1 * m0, 'k0': a0 * m0, 'natural_frequency_hz': float(np.sqrt(a0) / (2 * np.pi)),
            'damping_ratio': float(a1 / (2 * np.sqrt(a0))), 'dc_gain': float(model.num[-1] / a0)}


def mounted_table_parameters(model: FittedModel, m0: float) -> dict:
    """Table and structure parameters of a fourth-order fit of Eq. 4 (the form of Eq. 17), given the mass m0.

    With ``G0d = (b2 s^2 + b1 s + b0) / (s^4 + a3 s^3 + a2 s^2 + a1 s + a0)`` and Eq. 4 divided by m0 m1:
    ``b2 = k0/m0``, ``b1/b2 = c1/m1``, ``b0/b2 = k1/m1``, ``a3 = c1/m1 + (c0 + c1)/m0`` and
    ``a2 = k1/m1 + c0 c1/(m0 m1) + (k0 + k1)/m0``, which give k0, then m1, c1, k1 and c0.
    """
    if model.num.size != 3 or model.den.size != 5:
        raise ModelParameterError('mounted parameters need a fit of numerator degree 2 and denominator degree 4')
    b2, b1, b0 = model.num
    _, a3, a2, _a1, _a0 = model.den
    beta1, beta0 = b1 / b2, b0 / b2
    k0 = b2 * m0
    m1 = m0 * (a2 - beta0 - beta1 * (a3 - beta1) - b2) / (beta0 - beta1**2)
    c1, k1 = beta1 * m1, beta0 * m1
    c0 = m0 * (a3 - beta1) - c1
    return {'m0': m0, 'c0': float(c0), 'k0': float(k0), 'm1': float(m1), 'c1': float(c1), 'k1': float(k1)}
