"""The zero-order hold of a linear state space, and transfer function <-> state space.

``x' = A x + B u`` with ``u`` held over a step ``dt`` is exactly ``x[k+1] = Ad x[k] + Bd u[k]``, with ``Ad, Bd``
the blocks of ``expm([[A, B], [0, 0]] dt)`` (what ``scipy.signal.cont2discrete(..., method='zoh')`` computes).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Higham (2005), "The scaling and squaring method for the matrix exponential revisited", Table 2.3 (m = 13)
#: and the coefficients of the [13/13] Pade approximant.
_THETA13 = 5.371920351148152
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0, 129060195264000.0,
           10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0,
           1.0)


def expm(a: ArrayLike) -> NDArray[np.float64]:
    """Matrix exponential by scaling and squaring with the [13/13] Pade approximant (Higham 2005, Algorithm 2.3).

    Parameters
    ----------
    a : array_like, (n, n)
        A real square matrix.

    Returns
    -------
    ndarray, (n, n)
        ``exp(a)``, to a relative accuracy of a few units of round-off for the well-scaled systems of this project
        (``test_discrete_time`` compares it with ``scipy.linalg.expm``).
    """
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f'expm needs a square matrix, got shape {a.shape}')
    n = a.shape[0]
    if n == 0:
        return np.zeros((0, 0))
    norm = float(np.max(np.sum(np.abs(a), axis=0)))
    if norm == 0.0:
        return np.eye(n)              # exactly (the Pade solve would round the identity by an ulp)
    s = max(0, int(np.ceil(np.log2(norm / _THETA13)))) if norm > _THETA13 else 0
    a = a / 2.0 ** s
    b = _PADE13
    ident = np.eye(n)
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a2 @ a4
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2) + b[7] * a6 + b[5] * a4 + b[3] * a2 + b[1] * ident)
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 + b[0] * ident
    r = np.linalg.solve(v - u, v + u)
    for _ in range(s):
        r = r @ r
    return r


def zoh(a: ArrayLike, b: ArrayLike, dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Zero-order hold: ``(Ad, Bd)`` of ``x' = A x + B u`` with ``u`` held over each step ``dt``.

    Parameters
    ----------
    a : array_like, (n, n)
    b : array_like, (n, m)
    dt : float
        Step [s], > 0.

    Returns
    -------
    Ad, Bd : ndarray
        ``x[k+1] = Ad x[k] + Bd u[k]``.
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    n = a.shape[0]
    b = np.asarray(b, dtype=float).reshape(n, -1)
    if not dt > 0.0:
        raise ValueError(f'dt must be > 0 s, got {dt}')
    m = b.shape[1]
    em = np.vstack((np.hstack((a, b)), np.zeros((m, n + m))))
    ms = expm(dt * em)[:n, :]
    return ms[:, :n], ms[:, n:]


def tf2ss(num: ArrayLike, den: ArrayLike) -> tuple[NDArray[np.float64], ...]:
    """Controller canonical form ``(A, B, C, D)`` of a proper SISO ``num(s) / den(s)`` (descending powers).

    The same realisation as ``scipy.signal.tf2ss``: ``A`` has ``-den[1:] / den[0]`` in its first row and ones on
    its subdiagonal, ``B = e_1``.
    """
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), 'f')
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), 'f')
    if den.size == 0:
        raise ValueError('the denominator is zero')
    if num.size == 0:
        num = np.zeros(1)
    num, den = num / den[0], den / den[0]
    if num.size > den.size:
        raise ValueError(f'improper transfer function: numerator degree {num.size - 1} > denominator degree '
                         f'{den.size - 1}')
    k = den.size
    num = np.concatenate((np.zeros(k - num.size), num))
    d = np.array([[num[0]]])
    if k == 1:
        return np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), d
    a = np.vstack((-den[1:][np.newaxis, :], np.eye(k - 2, k - 1)))
    b = np.eye(k - 1, 1)
    c = num[np.newaxis, 1:] - np.outer(num[:1], den[1:])
    return a, b, c, d


def ss2tf(a: ArrayLike, b: ArrayLike, c: ArrayLike, d: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``num, den`` (descending powers, of equal length) of a SISO state space, as ``scipy.signal.ss2tf``.

    ``den = det(sI - A)`` and ``num = det(sI - A + B C) + (D - 1) den``.
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.asarray(b, dtype=float).reshape(a.shape[0], 1)
    c = np.asarray(c, dtype=float).reshape(1, a.shape[0])
    d = float(np.asarray(d, dtype=float).reshape(-1)[0])
    den = np.poly(a)
    num = np.poly(a - b @ c) + (d - 1.0) * den
    return num, den
