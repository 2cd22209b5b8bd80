"""Butterworth filters designed in discrete time: the analog prototype's poles, the band transformation and the
bilinear transform with pre-warping (what ``scipy.signal.butter(..., fs=...)`` computes, output ``ba``)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

BTYPES = ('lowpass', 'highpass', 'bandpass')


def butter(order: int, cutoff_hz: float | tuple[float, float], btype: str, fs: float,
           ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Digital Butterworth filter ``b, a`` (ascending powers of ``z^-1``).

    Parameters
    ----------
    order : int
        Order of the prototype (a band-pass has twice as many poles), >= 1.
    cutoff_hz : float or (float, float)
        The -3 dB frequency (low- and high-pass) or the band edges (band-pass) [Hz], in (0, fs / 2).
    btype : str
        ``lowpass``, ``highpass`` or ``bandpass``.
    fs : float
        Sampling frequency [Hz].

    Returns
    -------
    b, a : ndarray
        Numerator and denominator, ``a[0] = 1``.
    """
    if btype not in BTYPES:
        raise ValueError(f'btype must be one of {BTYPES}, got {btype!r}')
    if int(order) != order or order < 1:
        raise ValueError(f'order must be an integer >= 1, got {order}')
    wn = np.atleast_1d(np.asarray(cutoff_hz, dtype=float)) / (fs / 2.0)
    if wn.size != (2 if btype == 'bandpass' else 1):
        raise ValueError(f'a {btype} takes {"two band edges" if btype == "bandpass" else "one frequency"}, got '
                         f'{cutoff_hz}')
    if np.any(wn <= 0.0) or np.any(wn >= 1.0) or (wn.size == 2 and not wn[0] < wn[1]):
        raise ValueError(f'frequencies must satisfy 0 < f < fs / 2 = {fs / 2.0:g} Hz (band edges increasing), got '
                         f'{cutoff_hz}')
    # the analog prototype; the middle pole of an odd order is exactly real
    m = np.arange(-order + 1, order, 2, dtype=float)
    p = -np.exp(1j * np.pi * m / (2 * order))
    z = np.zeros(0, dtype=complex)
    k = 1.0
    warped = 4.0 * np.tan(np.pi * wn / 2.0)          # pre-warped, for the bilinear transform at fs = 2
    degree = p.size - z.size
    if btype == 'lowpass':
        z, p, k = z * warped[0], p * warped[0], k * warped[0] ** degree
    elif btype == 'highpass':
        k = k * np.real(np.prod(-z) / np.prod(-p))
        z, p = np.concatenate((warped[0] / z, np.zeros(degree))), warped[0] / p
    else:
        bw = warped[1] - warped[0]
        wo = np.sqrt(warped[0] * warped[1])
        z_lp, p_lp = (z * bw / 2).astype(complex), (p * bw / 2).astype(complex)
        z = np.concatenate((z_lp + np.sqrt(z_lp ** 2 - wo ** 2), z_lp - np.sqrt(z_lp ** 2 - wo ** 2),
                            np.zeros(degree)))
        p = np.concatenate((p_lp + np.sqrt(p_lp ** 2 - wo ** 2), p_lp - np.sqrt(p_lp ** 2 - wo ** 2)))
        k = k * bw ** degree
    # bilinear transform at fs = 2; zeros at infinity go to Nyquist
    degree = p.size - z.size
    fs2 = 4.0
    k = k * np.real(np.prod(fs2 - z) / np.prod(fs2 - p))
    z = np.concatenate(((fs2 + z) / (fs2 - z), -np.ones(degree)))
    p = (fs2 + p) / (fs2 - p)
    return _real(k * _poly(z)), _real(_poly(p))


def _poly(roots: NDArray) -> NDArray:
    """Coefficients of ``prod (x - r)``, highest power first."""
    a = np.ones(1, dtype=roots.dtype)
    for r in roots:
        a = np.convolve(a, np.array([1.0, -r], dtype=roots.dtype))
    return a


def _real(c: NDArray) -> NDArray[np.float64]:
    """The real coefficients of a polynomial whose roots come in conjugate pairs."""
    return np.asarray(np.real(c), dtype=float).copy()
