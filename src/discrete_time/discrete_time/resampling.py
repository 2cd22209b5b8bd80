"""Polyphase resampling: up by ``up``, a Kaiser-windowed FIR low-pass, down by ``down`` (what
``scipy.signal.resample_poly`` computes with its default window and zero padding)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

KAISER_BETA = 5.0


def lowpass_fir(up: int, down: int) -> tuple[NDArray[np.float64], int]:
    """The anti-aliasing FIR of a resampling by ``up / down`` (already reduced) and its half length.

    ``2 * 10 * max(up, down) + 1`` taps, cut-off at ``1 / max(up, down)`` of the Nyquist frequency, Kaiser window
    (beta = 5), unit gain at DC, times ``up`` (the gain the zeros of the up-sampling take away).
    """
    rate = max(up, down)
    half = 10 * rate
    taps = 2 * half + 1
    cutoff = 1.0 / rate
    m = np.arange(taps) - 0.5 * (taps - 1)
    h = cutoff * np.sinc(cutoff * m) * np.kaiser(taps, KAISER_BETA)
    h /= np.sum(h)
    return h * up, half


def resample_poly(x: ArrayLike, up: int, down: int) -> NDArray[np.float64]:
    """Resample ``x`` by ``up / down``: ``ceil(len(x) * up / down)`` samples, the signal outside taken as zero.

    Parameters
    ----------
    x : array_like
        The samples (1-D).
    up, down : int
        The factors, >= 1.

    Returns
    -------
    ndarray
        The resampled signal, aligned with ``x`` (no delay).
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f'resample_poly takes a 1-D signal, got shape {x.shape}')
    if int(up) != up or int(down) != down or up < 1 or down < 1:
        raise ValueError(f'up and down must be integers >= 1, got {up}, {down}')
    g = math.gcd(int(up), int(down))
    up, down = int(up) // g, int(down) // g
    if up == down == 1:
        return x.copy()
    n_out = -(-x.size * up // down)
    h, half = lowpass_fir(up, down)
    # The filtered up-sampled signal, one phase at a time (the zeros of the up-sampling skipped): its sample
    # i * up + p is sum_r h[p + r up] x[i - r]. The output sample j is its sample j * down + half (no delay).
    filtered = np.zeros(x.size * up + h.size - 1)
    for p in range(up):
        phase = np.convolve(x, h[p::up])
        filtered[p::up][:phase.size] = phase
    return filtered[half::down][:n_out].copy()
