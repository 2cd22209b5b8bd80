"""A record's baseline: the zero-phase Butterworth high-pass a shake table's reference is treated with.

A record integrated twice drifts (its acceleration's DC and the slow errors of its instrument); an operator
removes the drift, the *baseline*, before the table is asked for the displacement. Here it is the squared
magnitude of an order-2 Butterworth high-pass applied in the frequency domain (what filtering forward and backward
gives: zero phase, ``W(0) = 0``), on a transform zero-padded so that nothing wraps around. The feed-forward
(``nsbc_controller.feedforward``, paper Eq. 15) integrates its reference with the same weight, and a window of a
record takes its baseline from the whole record (``ground_motion.records.prepare_reference``), so both realise one
displacement.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Zero padding after a signal [s]: long enough for the slowest response that is treated (the feed-forward's
#: inverse of a lightly damped structure) not to wrap around.
PADDING_S = 60.0


def highpass_weight(freqs: ArrayLike, corner_hz: float, order: int = 2) -> NDArray[np.float64]:
    """Squared magnitude of an order-``order`` Butterworth high-pass (zero phase), ``W(0) = 0``."""
    f = np.abs(np.asarray(freqs, dtype=float))
    ratio = (f / corner_hz) ** (2 * order)
    return ratio / (1.0 + ratio)


def zero_phase_highpass(signal: ArrayLike, dt: float, corner_hz: float, padding: float = PADDING_S) -> NDArray[np.float64]:
    """``signal`` with its baseline removed: ``irfft(W(f) rfft(x))``, zero-padded by at least ``padding`` s.

    Parameters
    ----------
    signal : array_like
        One value per step, 1-D.
    dt : float
        Step [s].
    corner_hz : float
        Corner of the high-pass :func:`highpass_weight` [Hz].
    padding : float
        Zero padding after the signal [s], so the filter's response does not wrap around.

    Returns
    -------
    ndarray
        Same length as ``signal``.
    """
    x = np.asarray(signal, dtype=float)
    n_fft = 1 << int(np.ceil(np.log2(x.size + int(round(padding / dt)))))
    spectrum = np.fft.rfft(x, n_fft) * highpass_weight(np.fft.rfftfreq(n_fft, dt), corner_hz)
    return np.fft.irfft(spectrum, n_fft)[:x.size].copy()
