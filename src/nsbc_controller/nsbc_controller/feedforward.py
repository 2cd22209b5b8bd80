"""IBC feed-forward ``K_r r'' = G0a^-1 r''`` (paper Eq. 15), prepared from the whole reference before the run.

``G0a^-1`` contains a double integrator (``G0a = s^2 G0d``), so the inverse is computed offline in the frequency
domain on the discrete model (the same ``G0a(z)`` the online model runs, so the two agree exactly):

    U(f) = W(f) R(f) / G0a(exp(j 2 pi f dt))

with ``W`` the squared magnitude of a Butterworth high-pass (the record's baseline, ``discrete_time.baseline``:
a zero-phase treatment equivalent to filtering the reference forward and backward; order 2, corner ``highpass_hz``), which removes the DC and the
drift the double integration would otherwise give. The reference is zero-padded by ``padding`` seconds so the
slowly decaying response of the inverse (the structure's lightly damped zeros become poles of ``G0a^-1``) does
not wrap around. The command is advanced by the model delay, ``u[j] = U[j + advance]``, and brought to rest at
step 0 by a slow start correction (:func:`start_correction`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from discrete_time.baseline import PADDING_S, highpass_weight
from nsbc_controller.errors import ModelParameterError
from nsbc_controller.linear_model import DiscreteAccelerationModel
from nsbc_controller.settings import DEFAULT_HIGHPASS_HZ

DEFAULT_PADDING_S = PADDING_S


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
    return _zero_phase_inverse(r, model.dt, model.response, highpass_hz, padding, advance_steps)


def _zero_phase_inverse(r: NDArray[np.float64], dt: float, response, highpass_hz: float, padding: float,
                        advance: int = 0) -> NDArray[np.float64]:
    """``r`` divided by ``response(freqs)`` in the frequency domain with the zero-phase baseline high-pass ``W``,
    zero-padded by ``padding`` s, advanced by ``advance`` steps and brought to rest at step 0 (the treatment of
    Eq. 15, module docstring): the feed-forward's, and the reference's integration."""
    n_fft = 1 << int(np.ceil(np.log2(r.size + advance + int(round(padding / dt)))))
    spectrum = np.fft.rfft(r, n_fft)
    freqs = np.fft.rfftfreq(n_fft, dt)
    h = response(freqs)
    w = highpass_weight(freqs, highpass_hz)
    out = np.zeros_like(spectrum)
    nz = freqs > 0.0
    out[nz] = spectrum[nz] * w[nz] / h[nz]
    u = np.fft.irfft(out, n_fft)[advance:advance + r.size].copy()
    return u - start_correction(u, dt, highpass_hz)


def integrated_reference(reference: ArrayLike, dt: float, highpass_hz: float = DEFAULT_HIGHPASS_HZ,
                         padding: float = DEFAULT_PADDING_S) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The reference velocity and displacement of a reference acceleration, integrated as the feed-forward is.

    ``V(f) = W(f) R(f) / (j 2 pi f)`` and ``D(f) = -W(f) R(f) / (2 pi f)^2`` with the feed-forward's zero-phase
    high-pass weight ``W`` (:func:`highpass_weight`: no DC, no drift) on the same zero-padded transform, each
    brought to rest at step 0 by :func:`start_correction`, so a controller's reference motion is the one the
    feed-forward realises (paper Eq. 15, without the model).

    Returns
    -------
    velocity, displacement : ndarray
        One value per step [m/s], [m].
    """
    r = np.asarray(reference, dtype=float)
    if r.ndim != 1 or r.size == 0:
        raise ModelParameterError('reference must be a non-empty 1-D array')
    velocity = _zero_phase_inverse(r, dt, lambda f: 2j * np.pi * f, highpass_hz, padding)
    displacement = _zero_phase_inverse(r, dt, lambda f: (2j * np.pi * f) ** 2, highpass_hz, padding)
    return velocity, displacement


def start_correction(u: NDArray[np.float64], dt: float, corner_hz: float) -> NDArray[np.float64]:
    """Slow transient that brings a zero-phase command to rest at the start of the run.

    The zero-phase high-pass spreads the reference's low frequencies slightly backwards in time, so the command
    computed for step 0 is not exactly at rest, while the table is. Subtracting
    ``g(t) = (u0 + (u0' + lam u0) t) exp(-lam t)``, ``lam = 2 pi corner_hz`` (``g(0) = u0``, ``g'(0) = u0'``)
    starts the command at rest; its acceleration is of order ``lam^2 u0``, far below the reference.
    """
    if u.size < 2:
        return np.zeros_like(u)
    lam = 2.0 * np.pi * corner_hz
    t = np.arange(u.size) * dt
    u0 = u[0]
    slope = (u[1] - u[0]) / dt
    return (u0 + (slope + lam * u0) * t) * np.exp(-lam * t)
