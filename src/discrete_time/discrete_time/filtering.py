"""Filtering a whole signal: the bilinear transform of a transfer function, causal IIR filtering in transposed
direct form II, and zero-phase forward-backward filtering of second-order sections (what ``scipy.signal
.bilinear``, ``lfilter``, ``lfilter_zi`` and ``sosfiltfilt`` with odd padding compute).

The filtering runs in Python, a sample at a time: these are used once, to generate the built-in ground motion
(tens of milliseconds), where importing ``scipy.signal`` would cost 0.7 s.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import Polynomial
from numpy.typing import ArrayLike, NDArray


def bilinear(b: ArrayLike, a: ArrayLike, fs: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Digital ``b, a`` (ascending powers of ``z^-1``, ``a[0] = 1``) of the analog ``b(s) / a(s)`` (descending
    powers) by ``s = 2 fs (z - 1) / (z + 1)``, without pre-warping."""
    b = np.trim_zeros(np.atleast_1d(np.asarray(b, dtype=float)), 'f')
    a = np.trim_zeros(np.atleast_1d(np.asarray(a, dtype=float)), 'f')
    if a.size == 0 or not fs > 0.0:
        raise ValueError(f'bilinear needs a non-zero denominator and fs > 0, got a={a}, fs={fs}')
    fac = np.sqrt(fs * 2)          # split between numerator and denominator: no overflow for large fs and order
    zp1 = Polynomial((+1, 1)) / fac
    zm1 = Polynomial((-1, 1)) * fac
    n = max(a.size, b.size) - 1
    numerator = sum(b_ * zp1 ** (n - q) * zm1 ** q for q, b_ in enumerate(b[::-1]))
    denominator = sum(a_ * zp1 ** (n - p) * zm1 ** p for p, a_ in enumerate(a[::-1]))
    num, den = numerator.coef[::-1].copy(), denominator.coef[::-1].copy()
    return num / den[0], den / den[0]


def _normalized(b: ArrayLike, a: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    while a.size > 1 and a[0] == 0.0:
        a = a[1:]
    if a.size == 0 or a[0] == 0.0:
        raise ValueError('the denominator needs a non-zero coefficient')
    if a[0] != 1.0:
        b, a = b / a[0], a / a[0]
    n = max(a.size, b.size)
    return np.pad(b, (0, n - b.size)), np.pad(a, (0, n - a.size))


def lfilter(b: ArrayLike, a: ArrayLike, x: ArrayLike, zi: ArrayLike | None = None,
            ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Filter ``x`` by ``b(z^-1) / a(z^-1)`` (transposed direct form II); return the output and the final state.

    ``zi`` is the initial state (``max(len(a), len(b)) - 1`` values; zeros by default).
    """
    b, a = _normalized(b, a)
    n = b.size - 1
    z = [0.0] * n if zi is None else [float(v) for v in np.asarray(zi, dtype=float).reshape(-1)]
    if len(z) != n:
        raise ValueError(f'the initial state needs {n} values, got {len(z)}')
    bl, al = b.tolist(), a.tolist()
    out = []
    keep = out.append
    for v in np.asarray(x, dtype=float).tolist():
        y = z[0] + bl[0] * v if n else bl[0] * v
        for i in range(n - 1):
            z[i] = z[i + 1] + bl[i + 1] * v - al[i + 1] * y
        if n:
            z[n - 1] = bl[n] * v - al[n] * y
        keep(y)
    return np.array(out), np.array(z)


def lfilter_zi(b: ArrayLike, a: ArrayLike) -> NDArray[np.float64]:
    """The state of :func:`lfilter` in the steady state of a unit step input."""
    b, a = _normalized(b, a)
    n = b.size
    companion = np.zeros((n - 1, n - 1))
    companion[0, :] = -a[1:] / a[0]
    companion[1:, :-1] += np.eye(n - 2)
    i_minus_a = np.eye(n - 1) - companion.T
    return np.linalg.solve(i_minus_a, b[1:] - a[1:] * b[0])


def sosfiltfilt(sos: ArrayLike, x: ArrayLike) -> NDArray[np.float64]:
    """Zero-phase filtering of ``x`` by the second-order sections ``sos`` (rows ``b0 b1 b2 a0 a1 a2``): forward,
    then backward, from the steady state of each end, ``x`` extended at both ends by its odd reflection over
    ``3 * (2 * sections + 1)`` samples (fewer when the sections have trailing zeros)."""
    sos = np.atleast_2d(np.asarray(sos, dtype=float))
    x = np.asarray(x, dtype=float)
    if sos.shape[1] != 6 or x.ndim != 1:
        raise ValueError(f'sosfiltfilt takes sections of 6 coefficients and a 1-D signal, got {sos.shape}, {x.shape}')
    ntaps = 2 * sos.shape[0] + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    edge = 3 * ntaps
    if x.size <= edge:
        raise ValueError(f'the signal must be longer than {edge} samples, got {x.size}')
    ext = np.concatenate((2 * x[0] - x[edge:0:-1], x, 2 * x[-1] - x[-2:-(edge + 2):-1]))
    zi, scale = [], 1.0
    for section in sos:
        zi.append(scale * lfilter_zi(section[:3], section[3:]))
        scale *= np.sum(section[:3]) / np.sum(section[3:])

    zi = np.array(zi)
    y = sosfilt(sos, ext, zi * ext[0])
    y = sosfilt(sos, y[::-1], zi * y[-1])[::-1]
    return y[edge:-edge]


def sosfilt(sos: ArrayLike, x: ArrayLike, zi: ArrayLike) -> NDArray[np.float64]:
    """Filter ``x`` by the cascade of second-order sections ``sos`` (``a0 = 1``) from the state ``zi`` (sections,
    2): each section in transposed direct form II, a sample through every section before the next."""
    rows = [tuple(float(v) for v in row) for row in np.atleast_2d(np.asarray(sos, dtype=float))]
    if any(row[3] != 1.0 for row in rows):
        raise ValueError('second-order sections need a0 = 1')
    state = [[float(v) for v in z] for z in np.asarray(zi, dtype=float).reshape(len(rows), 2)]
    out = []
    keep = out.append
    for v in np.asarray(x, dtype=float).tolist():
        for (b0, b1, b2, _, a1, a2), z in zip(rows, state):
            y = b0 * v + z[0]
            z[0] = b1 * v - a1 * y + z[1]
            z[1] = b2 * v - a2 * y
            v = y
        keep(v)
    return np.array(out)
