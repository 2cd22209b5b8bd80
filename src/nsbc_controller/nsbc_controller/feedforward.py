"""IBC feed-forward ``K_r r'' = G0a^-1 r''`` (paper Eq. 15), prepared from the whole reference before the run.

``G0a^-1`` contains a double integrator (``G0a = s^2 G0d``), so the inverse is computed offline in the frequency
domain on the discrete model (the same ``G0a(z)`` the online model runs, so the two agree exactly):

    U(f) = W(f) R(f) / G0a(exp(j 2 pi f dt))

with ``W`` the squared magnitude of a Butterworth high-pass (a zero-phase baseline treatment equivalent to
filtering the reference forward and backward; order 2, corner ``highpass_hz``), which removes the DC and the
drift the double integration would otherwise give. The reference is zero-padded by ``padding`` seconds so the
slowly decaying response of the inverse (the structure's lightly damped zeros become poles of ``G0a^-1``) does
not wrap around. Finally the command is advanced by the model delay: ``u[j] = U[j + advance]``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from nsbc_controller.errors import ModelParameterError
from nsbc_controller.linear_model import DiscreteAccelerationModel

DEFAULT_HIGHPASS_HZ = 0.05
DEFAULT_PADDING_S = 60.0


def highpass_weight(freqs: ArrayLike, corner_hz: float, order: int = 2) -> NDArray[np.float64]:
    """Squared magnitude of an order-``order`` Butterworth high-pass (zero phase), ``W(0) = 0``."""
    f = np.abs(np.asarray(freqs, dtype=float))
    ratio = (f / corner_hz) ** (2 * order)
    return ratio / (1.0 + ratio)


def prepare_feedforward(reference: ArrayLike, model: DiscreteAccelerationModel, advance_steps: int,
                        highpass_hz: float = DEFAULT_HIGHPASS_HZ,
                        padding: float = DEFAULT_PADDING_S) -> NDArray[np.float64]:
    """Feed-forward command for a whole reference acceleration.

    Parameters
    ----------
    reference : array_like
        Reference acceleration r'' at every step [m/s^2].
    model : DiscreteAccelerationModel
        Linear model G0a(z) (undelayed).
    advance_steps : int
        Time advance in steps: the model delay tau_bar / dt.
    highpass_hz : float
        Corner of the zero-phase high-pass baseline treatment [Hz], in (0, 1).
    padding : float
        Zero padding after the reference [s].

    Returns
    -------
    ndarray
        ``u_ff[j]``, the feed-forward command applied at step j [m], same length as ``reference``.
    """
    r = np.asarray(reference, dtype=float)
    if r.ndim != 1 or r.size == 0:
        raise ModelParameterError('reference must be a non-empty 1-D array')
    if not 0.0 < highpass_hz < 1.0:
        raise ModelParameterError(f'feed-forward high-pass corner must be in (0, 1) Hz, got {highpass_hz}')
    if advance_steps < 0:
        raise ModelParameterError(f'advance must be >= 0 steps, got {advance_steps}')
    n_pad = r.size + advance_steps + int(round(padding / model.dt))
    n_fft = 1 << int(np.ceil(np.log2(n_pad)))
    spectrum = np.fft.rfft(r, n_fft)
    freqs = np.fft.rfftfreq(n_fft, model.dt)
    h = model.response(freqs)
    w = highpass_weight(freqs, highpass_hz)
    out = np.zeros_like(spectrum)
    nz = freqs > 0.0
    out[nz] = spectrum[nz] * w[nz] / h[nz]
    u = np.fft.irfft(out, n_fft)
    return u[advance_steps:advance_steps + r.size].copy()
