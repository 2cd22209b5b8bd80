"""Nonlinear-signal feedback ``K_sigma = -G0a^-1 F_sigma`` (paper Eq. 10, 14, 15) and error feedback ``K_e``.

``F_sigma`` is the second-order Butterworth band-pass of the paper (0.2-20 Hz by default), designed directly in
discrete time (``discrete_time.butterworth.butter``, bilinear). Its numerator ``b0 (1 - z^-2)^2`` contains ``(1 - z^-1)^2``,
which cancels the double zero at ``z = 1`` of the discrete ``G0a(z)`` exactly, so

    K_sigma(z) = -b0 (1 + z^-1)^2 A_G(z) / (A_bp(z) B_G,reduced(z))

is a stable filter (its poles: the band-pass poles and the model's zeros) run causally, one step at a time.
Designing in discrete time on the model the controller runs keeps K_sigma the exact inverse of that model in
the band. The sign follows Eq. 9-10: with an exact model and no delay the feedback cancels sigma.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import polynomial as P

from discrete_time.butterworth import butter
from nsbc_controller.errors import ModelParameterError
from nsbc_controller.filters import DiscreteFilter
from nsbc_controller.linear_model import DiscreteAccelerationModel
from shake_table_paper.values import FEEDBACK_BAND_HZ


def bandpass(band_hz: tuple[float, float], dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Second-order Butterworth band-pass (4th-order filter) in ascending powers of z^-1."""
    lo, hi = band_hz
    nyquist = 0.5 / dt
    if not 0.0 < lo < hi < nyquist:
        raise ModelParameterError(
            f'feedback band must satisfy 0 < low < high < Nyquist ({nyquist:g} Hz), got {band_hz}')
    b, a = butter(2, (lo, hi), 'bandpass', fs=1.0 / dt)
    return np.asarray(b, dtype=float), np.asarray(a, dtype=float)


def inverse_bandpass_coefficients(model: DiscreteAccelerationModel,
                                  band_hz: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of ``G0a(z)^-1 F(z)`` with the double zero at 1 cancelled (ascending powers of z^-1)."""
    b_bp, a_bp = bandpass(band_hz, model.dt)
    # butter(2) band-pass numerator is b0 * (1 - z^-2)^2 = b0 (1 - z^-1)^2 (1 + z^-1)^2.
    b0 = b_bp[0]
    num = b0 * P.polymul(P.polymul([1.0, 1.0], [1.0, 1.0]), model.a)
    den = P.polymul(a_bp, model.b_reduced)
    return num, den


def nonlinear_signal_feedback(model: DiscreteAccelerationModel,
                              band_hz: tuple[float, float] = FEEDBACK_BAND_HZ,
                              gain: float = 1.0) -> DiscreteFilter:
    """``K_sigma(z) = -gain G0a(z)^-1 F_sigma(z)``: the NSBC feedback filter, acting on sigma'' [m/s^2] -> [m].

    ``gain`` is 1 in the paper; a negative gain inverts the feedback (the unstable controller of the safety
    tests).
    """
    num, den = inverse_bandpass_coefficients(model, band_hz)
    flt = DiscreteFilter(-gain * num, den)
    if not flt.is_stable():
        raise ModelParameterError('K_sigma is unstable: the linear model has zeros outside the unit circle')
    return flt


def error_feedback(model: DiscreteAccelerationModel, gain: float,
                   band_hz: tuple[float, float] = FEEDBACK_BAND_HZ) -> DiscreteFilter:
    """``K_e(z) = gain * G0a(z)^-1 F_e(z)`` (Eq. 10) with ``F_e`` the same band-pass, on e'' = r'' - y0''."""
    if not gain >= 0.0:
        raise ModelParameterError(f'error-feedback gain must be >= 0, got {gain}')
    num, den = inverse_bandpass_coefficients(model, band_hz)
    return DiscreteFilter(gain * num, den)
