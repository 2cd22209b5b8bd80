"""Similarity indices S_t and S_f of paper Eq. 12.

Both indices are ``100 / (1 + MSE / MS)`` in percent: 100 for identical signals, 50 when the error has the
energy of the reference. ``S_t`` compares the time histories; ``S_f`` compares Fourier amplitude spectra on the
band 0.01-20 Hz, so it ignores phase and everything outside the band.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from metrics.errors import SignalMismatchError

#: Band of S_f in the paper (Section 3): 0.01-20.0 Hz.
PAPER_BAND_HZ: tuple[float, float] = (0.01, 20.0)


def _as_pair(reference: ArrayLike, response: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r = np.asarray(reference, dtype=float)
    y = np.asarray(response, dtype=float)
    if r.ndim != 1 or y.ndim != 1:
        raise SignalMismatchError(f'signals must be 1-D, got shapes {r.shape} and {y.shape}')
    if r.size != y.size:
        raise SignalMismatchError(f'reference has {r.size} samples but response has {y.size}')
    if r.size == 0:
        raise SignalMismatchError('cannot score empty signals')
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(y))):
        raise SignalMismatchError('signals contain NaN or infinite values')
    return r, y


def similarity(error_energy: float, reference_energy: float) -> float:
    """Return ``100 / (1 + error_energy / reference_energy)`` (the common form of Eq. 12).

    Parameters
    ----------
    error_energy : float
        Sum of squared differences, >= 0.
    reference_energy : float
        Sum of squares of the reference, > 0.

    Returns
    -------
    float
        Similarity in percent, in (0, 100].
    """
    if reference_energy <= 0.0:
        raise SignalMismatchError('the reference has no energy: similarity is undefined')
    return 100.0 / (1.0 + error_energy / reference_energy)


def time_similarity(reference: ArrayLike, response: ArrayLike) -> float:
    """S_t of paper Eq. 12: similarity of two time histories.

    Parameters
    ----------
    reference, response : array_like
        Equally long, equally sampled signals (e.g. reference and table acceleration).

    Returns
    -------
    float
        ``100 / (1 + sum((r - y)^2) / sum(r^2))`` in percent.
    """
    r, y = _as_pair(reference, response)
    return similarity(float(np.sum((r - y) ** 2)), float(np.sum(r**2)))


def fourier_amplitude(signal: ArrayLike, dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One-sided Fourier amplitude spectrum ``|X(f)| * dt`` on the plain FFT grid.

    Parameters
    ----------
    signal : array_like
        Uniformly sampled signal.
    dt : float
        Sampling interval [s].

    Returns
    -------
    freqs : ndarray
        Frequencies [Hz], ``k / (N dt)``.
    amplitude : ndarray
        Fourier amplitude [signal unit * s].
    """
    x = np.asarray(signal, dtype=float)
    if dt <= 0.0:
        raise SignalMismatchError(f'dt must be > 0, got {dt}')
    return np.fft.rfftfreq(x.size, dt), np.abs(np.fft.rfft(x)) * dt


def frequency_similarity(reference: ArrayLike, response: ArrayLike, dt: float,
                         band: tuple[float, float] = PAPER_BAND_HZ) -> float:
    """S_f of paper Eq. 12: similarity of Fourier amplitude spectra inside ``band``.

    Implements Eq. 12 as written, on plain (unwindowed, unsmoothed) FFT bins; ``docs/reproduction.md``
    discusses why the paper's S_f for nonlinear IBC cannot come from this convention.

    Parameters
    ----------
    reference, response : array_like
        Equally long signals sampled at ``dt``.
    dt : float
        Sampling interval [s].
    band : (float, float)
        Closed frequency band [Hz]; default 0.01-20 Hz as in the paper.

    Returns
    -------
    float
        ``100 / (1 + sum((A_r - A_y)^2) / sum(A_r^2))`` over the bins inside ``band``, in percent.
    """
    r, y = _as_pair(reference, response)
    lo, hi = band
    if not 0.0 <= lo < hi:
        raise SignalMismatchError(f'band must satisfy 0 <= low < high, got {band}')
    freqs, a_r = fourier_amplitude(r, dt)
    _, a_y = fourier_amplitude(y, dt)
    inside = (freqs >= lo) & (freqs <= hi)
    if not np.any(inside):
        raise SignalMismatchError(f'no FFT bin inside {band} Hz for {r.size} samples at dt={dt}')
    return similarity(float(np.sum((a_r[inside] - a_y[inside]) ** 2)), float(np.sum(a_r[inside] ** 2)))


@dataclass(frozen=True)
class Scores:
    """Both indices of Eq. 12 for one run."""

    s_t: float
    s_f: float
    samples: int


def score(reference: ArrayLike, response: ArrayLike, dt: float,
          band: tuple[float, float] = PAPER_BAND_HZ) -> Scores:
    """Compute S_t and S_f (Eq. 12) of ``response`` against ``reference``."""
    r, y = _as_pair(reference, response)
    return Scores(s_t=time_similarity(r, y), s_f=frequency_similarity(r, y, dt, band), samples=int(r.size))


def score_present(reference: ArrayLike, response: ArrayLike, present: ArrayLike, dt: float,
                  band: tuple[float, float] = PAPER_BAND_HZ) -> Scores:
    """Score the steps whose data are all there, and never a silent prefix.

    Parameters
    ----------
    reference, response : array_like
        The signals over the scored range (values where ``present`` is False are ignored).
    present : array_like of bool
        Steps whose reference and response both arrived.
    dt : float
        Sampling interval [s].

    Returns
    -------
    Scores
        With every step present, :func:`score`. With steps missing, S_t (Eq. 12) over the steps present and
        ``S_f = NaN``: a Fourier spectrum needs every sample, and filling the gaps would score data that does
        not exist. ``samples`` is the number of steps scored.
    """
    mask = np.asarray(present, dtype=bool)
    r = np.asarray(reference, dtype=float)
    y = np.asarray(response, dtype=float)
    if mask.all():
        return score(r, y, dt, band)
    n = int(np.count_nonzero(mask))
    if n == 0:
        raise SignalMismatchError('no step has both a reference and a response')
    return Scores(s_t=time_similarity(r[mask], y[mask]), s_f=float('nan'), samples=n)


class RunningScore:
    """Collects (reference, response) samples one step at a time and scores them at the end.

    Used by the online scorer node. Samples are stored by step index into preallocated arrays, so answers that
    arrive out of order land in the right place and a step received twice is counted once.

    Parameters
    ----------
    capacity : int
        Number of steps of the run.
    dt : float
        Sampling interval [s].
    """

    def __init__(self, capacity: int, dt: float) -> None:
        if capacity <= 0:
            raise SignalMismatchError(f'capacity must be > 0, got {capacity}')
        self.dt = dt
        self._reference = np.zeros(capacity)
        self._response = np.zeros(capacity)
        self._have_reference = np.zeros(capacity, dtype=bool)
        self._have_response = np.zeros(capacity, dtype=bool)

    def add_reference(self, step: int, value: float) -> None:
        """Store the reference acceleration of ``step``; steps beyond the capacity are ignored."""
        if 0 <= step < self._reference.size:
            self._reference[step] = value
            self._have_reference[step] = True

    def set_reference(self, values) -> None:
        """Store the reference of every step at once (the run's own reference, known before it starts): zero
        for the steps beyond its end (the ramp to neutral), ignored beyond the capacity."""
        values = np.asarray(values, dtype=float)[:self._reference.size]
        self._reference[:] = 0.0
        self._reference[:values.size] = values
        self._have_reference[:] = True

    def add_response(self, step: int, value: float) -> None:
        """Store the measured response of ``step``; steps beyond the capacity are ignored."""
        if 0 <= step < self._response.size:
            self._response[step] = value
            self._have_response[step] = True

    @property
    def complete_steps(self) -> int:
        """Length of the leading run of steps for which both signals are present."""
        both = self._have_reference & self._have_response
        missing = np.flatnonzero(~both)
        return int(both.size if missing.size == 0 else missing[0])

    def present_steps(self, steps: int | None = None) -> int:
        """Steps among the first ``steps`` (default: all) for which both signals are present."""
        n = self._reference.size if steps is None else min(steps, self._reference.size)
        return int(np.count_nonzero(self._have_reference[:n] & self._have_response[:n]))

    def result(self, steps: int | None = None, band: tuple[float, float] = PAPER_BAND_HZ) -> Scores:
        """Score the first ``steps`` steps of the run (default: all) with :func:`score_present`."""
        n = self._reference.size if steps is None else min(steps, self._reference.size)
        return score_present(self._reference[:n], self._response[:n],
                             self._have_reference[:n] & self._have_response[:n], self.dt, band)
