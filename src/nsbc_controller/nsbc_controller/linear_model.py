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

from discrete_time.hold import ss2tf, tf2ss, zoh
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


def first_mode_model(m0: float, c0: float, k0: float, mass: ArrayLike, damping: ArrayLike,
                     stiffness: ArrayLike) -> PhysicalModel:
    """The controller's Eq. 13 model of the table carrying any linear structure: its first mode as the SDOF.

    Parameters
    ----------
    m0, c0, k0 : float
        The table's equivalent mass [kg], damping [N s/m] and stiffness [N/m] (Eq. 1, 16).
    mass, damping, stiffness : array_like, (n + 1, n + 1)
        The structure's ``M``, ``C``, ``K`` over ``[y0, x_1 .. x_n]``, index 0 the DOF it shares with the table
        (``ShearBuildingParameters.linearization``, ``OpenSeesStructure.linearization``).

    Returns
    -------
    PhysicalModel
        ``m1 = M1*``, ``k1 = w1^2 M1*``, ``c1 = 2 zeta1 w1 M1*`` (the first mode's effective mass, frequency and
        damping ratio on a fixed base) and ``m0`` plus the rest of the structure's mass, moving with the table.

    Notes
    -----
    Derived once for any n in modal coordinates: the influence vector of a base translation ``iota = -K_ss^-1
    K_sb`` (all ones for a shear building), the first mode ``phi`` of ``(K_ss, M_ss)``, ``L = phi^T M_ss iota``,
    ``M1* = L^2 / (phi^T M_ss phi)``. A one-storey structure gives its own m1, c1, k1 exactly. The whole n-storey
    ``G0d`` is not used: its discrete ``G0a(z)`` has 2n + 2 poles within 0.3 % of ``z = 1`` at 1 kHz, and the
    controller's direct-form filters of such a polynomial lose the low frequencies to round-off (a linear
    3-storey IBC scored 65 % with it); the first mode carries the base shear the NDE feeds back.
    """
    mass, damping, stiffness = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (mass, damping, stiffness))
    n = mass.shape[0]
    if not (mass.shape == damping.shape == stiffness.shape == (n, n)) or n < 2:
        raise ModelParameterError(f'structure matrices must be square, of one size and hold the base and at least '
                                  f'one DOF, got {mass.shape}, {damping.shape}, {stiffness.shape}')
    if not all(np.all(np.isfinite(v)) for v in (mass, damping, stiffness)):
        raise ModelParameterError('structure matrices must be finite')
    from scipy.linalg import eigh          # here: the structure files' linearisation, not every command's start
    m_ss, c_ss, k_ss = mass[1:, 1:], damping[1:, 1:], stiffness[1:, 1:]
    try:
        iota = -np.linalg.solve(k_ss, stiffness[1:, 0])
        w2, phi = eigh(k_ss, m_ss)
    except np.linalg.LinAlgError as err:
        raise ModelParameterError(f'the structure on a fixed base has no modes: {err}') from err
    if not w2[0] > 0.0:
        raise ModelParameterError('the structure on a fixed base is not stable (first eigenvalue <= 0)')
    p = phi[:, 0]
    modal_mass = float(p @ m_ss @ p)
    effective = float(p @ m_ss @ iota) ** 2 / modal_mass
    omega = float(np.sqrt(w2[0]))
    zeta = float(p @ c_ss @ p) / (2.0 * omega * modal_mass)
    total = float(iota @ m_ss @ iota) + float(mass[0, 0])
    return PhysicalModel(m0=m0 + total - effective, c0=c0, k0=k0, m1=effective, c1=2.0 * zeta * omega * effective,
                         k1=omega ** 2 * effective)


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
        ad, bd = zoh(a_c, b_c, dt)
        n = ad.shape[0]
        c_acc = c_v @ (ad - np.eye(n)) / dt
        d_acc = c_v @ bd / dt
        num_z, den_z = ss2tf(ad, bd, c_acc, d_acc)
        # ss2tf: descending powers of z with equal lengths -> ascending powers of z^-1.
        self.b = np.asarray(num_z, dtype=float)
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
