"""Linear model of the controlled system (paper Eq. 4, 13, 16, 17) in continuous and discrete time.

The model maps the control input ``u`` [m] to the table displacement (``G0d``) and acceleration
(``G0a = s^2 G0d``). It is given either by physical parameters (Eq. 13) or by an identified transfer function
(Eq. 16, 17). The discrete model used online and inverted for the feed-forward follows the plant's sensor
convention: input held over each step, acceleration averaged over the step, ``a[k] = (v[k+1] - v[k]) / dt``.
With this convention the discrete ``G0a(z)`` has a double zero at exactly ``z = 1`` (no response to a constant
or a ramp), which the feed-forward and the feedback filter cancel explicitly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P
from numpy.typing import ArrayLike, NDArray
from scipy.signal import cont2discrete, ss2tf, tf2ss

from nsbc_controller.errors import ModelParameterError
from shake_table_graph.schema import param
from shake_table_paper.values import STRUCTURE_C1, STRUCTURE_K1, STRUCTURE_M1, TABLE_C0, TABLE_K0, TABLE_M0


@dataclass(frozen=True)
class PhysicalModel:
    """Parameters of the linear model (Eq. 13): table {m0, c0, k0} and, when ``m1 > 0``, a structure.

    Defaults: the bare table of Eq. 16 carrying the linear structure of Section 3.1.
    """

    m0: float = param(TABLE_M0, 'model table mass', 'kg', 1e-3, 1e7)
    c0: float = param(TABLE_C0, 'model table damping', 'N s/m', 0.0, 1e10)
    k0: float = param(TABLE_K0, 'model table stiffness', 'N/m', 1e-3, 1e12)
    m1: float = param(STRUCTURE_M1, 'model structure mass (0 = bare table)', 'kg', 0.0, 1e6)
    c1: float = param(STRUCTURE_C1, 'model structure damping', 'N s/m', 0.0, 1e9)
    k1: float = param(STRUCTURE_K1, 'model structure stiffness', 'N/m', 0.0, 1e12)

    def validate(self) -> None:
        """Raise ModelParameterError for a non-physical parameter."""
        for name in ('m0', 'k0'):
            if not getattr(self, name) > 0.0:
                raise ModelParameterError(f'model parameter {name} must be > 0, got {getattr(self, name)}')
        for name in ('c0', 'm1', 'c1', 'k1'):
            if not getattr(self, name) >= 0.0:
                raise ModelParameterError(f'model parameter {name} must be >= 0, got {getattr(self, name)}')
        if self.m1 > 0.0 and not self.k1 > 0.0:
            raise ModelParameterError('a structure with mass m1 > 0 needs a stiffness k1 > 0')

    def displacement_tf(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``G0d(s) = k0 N1 / D`` of Eq. 4/13, descending powers of s.

        ``N1 = m1 s^2 + c1 s + k1``, ``D = (m0 s^2 + (c0 + c1) s + k0 + k1) N1 - (c1 s + k1)^2``; without a
        structure ``G0d = k0 / (m0 s^2 + c0 s + k0)`` (Eq. 1).
        """
        self.validate()
        if self.m1 == 0.0:
            return np.array([self.k0]), np.array([self.m0, self.c0, self.k0])
        n1 = np.array([self.m1, self.c1, self.k1])
        table = np.array([self.m0, self.c0 + self.c1, self.k0 + self.k1])
        coupling = np.array([self.c1, self.k1])
        den = np.polysub(np.polymul(table, n1), np.polymul(coupling, coupling))
        return self.k0 * n1, den


def _validated_tf(num: ArrayLike, den: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), 'f')
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), 'f')
    if num.size == 0 or den.size == 0:
        raise ModelParameterError('transfer function has an empty numerator or denominator')
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
        raise ModelParameterError('transfer function coefficients must be finite')
    if den.size - num.size < 2:
        raise ModelParameterError(
            f'displacement model must have relative degree >= 2 (got numerator degree {num.size - 1}, '
            f'denominator degree {den.size - 1}): a table displacement cannot follow its command instantly')
    if np.any(np.real(np.roots(den)) >= 0.0):
        raise ModelParameterError('displacement model is not stable (a pole has real part >= 0)')
    return num / den[0], den / den[0]


class DiscreteAccelerationModel:
    """Discrete ``G0a(z)`` from the command held over a step to the step-mean table acceleration.

    Parameters
    ----------
    num, den : array_like
        ``G0d(s)`` in descending powers of s (relative degree >= 2, stable).
    dt : float
        Control period [s].

    Attributes
    ----------
    b, a : ndarray
        ``G0a(z)`` in ascending powers of ``z^-1`` (``a[0] = 1``).
    b_reduced : ndarray
        Numerator with the double zero at ``z = 1`` divided out: ``b = (1 - z^-1)^2 b_reduced``.
    """

    def __init__(self, num: ArrayLike, den: ArrayLike, dt: float) -> None:
        if not dt > 0.0:
            raise ModelParameterError(f'dt must be > 0 s, got {dt}')
        self.num_s, self.den_s = _validated_tf(num, den)
        self.dt = dt
        a_c, b_c, c_c, _ = tf2ss(self.num_s, self.den_s)
        # Velocity output C A x (C B = 0 for relative degree >= 2).
        c_v = c_c @ a_c
        ad, bd, *_ = cont2discrete((a_c, b_c, c_c, np.zeros((1, 1))), dt, method='zoh')
        n = ad.shape[0]
        c_acc = c_v @ (ad - np.eye(n)) / dt
        d_acc = c_v @ bd / dt
        num_z, den_z = ss2tf(ad, bd, c_acc, d_acc)
        # ss2tf: descending powers of z with equal lengths -> ascending powers of z^-1.
        self.b = np.asarray(num_z[0], dtype=float)
        self.a = np.asarray(den_z, dtype=float)
        quotient, remainder = P.polydiv(self.b, [1.0, -2.0, 1.0])
        if np.max(np.abs(remainder)) > 1e-8 * np.max(np.abs(self.b)):
            raise ModelParameterError('discrete acceleration model lacks its double zero at z = 1')
        self.b_reduced = np.asarray(quotient, dtype=float)

    @classmethod
    def from_physical(cls, model: PhysicalModel, dt: float) -> DiscreteAccelerationModel:
        """Discrete model of Eq. 13 for the parameters ``model``."""
        num, den = model.displacement_tf()
        return cls(num, den, dt)

    def continuous_response(self, freqs: ArrayLike) -> NDArray[np.complex128]:
        """``G0a(j 2 pi f) = (j 2 pi f)^2 G0d(j 2 pi f)`` of the continuous model."""
        s = 2j * np.pi * np.asarray(freqs, dtype=float)
        return s**2 * np.polyval(self.num_s, s) / np.polyval(self.den_s, s)

    def response(self, freqs: ArrayLike) -> NDArray[np.complex128]:
        """Frequency response of the discrete ``G0a(z)`` at ``z = exp(j 2 pi f dt)``."""
        zi = np.exp(-2j * np.pi * np.asarray(freqs, dtype=float) * self.dt)
        return P.polyval(zi, self.b) / P.polyval(zi, self.a)

    def zeros(self) -> NDArray[np.complex128]:
        """Zeros of ``G0a(z)`` other than the double zero at 1 (poles of the inverse)."""
        # Ascending powers of z^-1 -> roots in z of the reversed polynomial.
        return np.roots(self.b_reduced) if self.b_reduced.size > 1 else np.array([])
