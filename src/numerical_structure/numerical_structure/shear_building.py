"""A shear building on the table: n storeys, each with its mass, stiffness, hysteresis law and damping.

Floors ``i = 1..n`` with absolute displacements ``x_i`` over the table ``x_0 = y0``; storey ``i`` joins floor
``i - 1`` to floor ``i`` with the drift ``delta_i = x_i - x_{i-1}``. In the relative displacements ``r = x - 1 y0``::

    M (r'' + 1 y0'') + C r' + K r + T q = 0,       K = T diag(k) T^T,   delta = T^T r

with ``T`` the storey-to-floor incidence (``T[i, i] = 1``, ``T[i - 1, i] = -1``), ``k`` the storeys' initial
stiffnesses and ``q`` their springs' excess forces (:mod:`numerical_structure.springs`). The damping acts on the
relative velocities: per storey ``C = T diag(c) T^T``, or Rayleigh ``C = a0 M + a1 K`` from two modal damping
ratios. A one-storey building is the paper's SDOF (Eq. 3).

The structure is integrated as the SDOF is (:class:`~numerical_structure.integrator.MultiSpringIntegrator`): the
table motion ramps over the step, elastic steps are exact, yielding steps are sub-stepped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from numerical_structure.errors import StructureParameterError
from numerical_structure.integrator import MultiSpringIntegrator
from numerical_structure.springs import (BoucWenSpring, LinearSpring, RestoringForce, TrilinearParameters,
                                         bilinear_spring, trilinear_spring)
from numerical_structure.structure import StructureResponse

#: The hysteresis laws of a storey.
LAWS = ('linear', 'bilinear', 'trilinear', 'bouc_wen')


@dataclass(frozen=True)
class Storey:
    """One storey and the floor it carries.

    Attributes
    ----------
    mass : float
        Mass of the floor above the storey [kg], > 0.
    stiffness : float
        Initial storey stiffness k [N/m], > 0.
    law : str
        Hysteresis law: ``linear``, ``bilinear`` (``yield_drift``, ``alpha``), ``trilinear`` (paper Eq. 11:
        ``delta11``, ``delta12``, ``r11``, ``r12``) or ``bouc_wen`` (``yield_drift``, ``alpha``, ``n``, ``beta``,
        ``gamma``).
    damping : float
        Storey dashpot c [N s/m] (used when the building's damping is ``storey``).
    """

    mass: float
    stiffness: float
    law: str = 'linear'
    damping: float = 0.0
    yield_drift: float = 0.0
    alpha: float = 0.0
    delta11: float = TrilinearParameters().delta11
    delta12: float = TrilinearParameters().delta12
    r11: float = TrilinearParameters().r11
    r12: float = TrilinearParameters().r12
    n: float = 2.0
    beta: float = 0.5
    gamma: float = 0.5

    def make_spring(self) -> RestoringForce:
        """A fresh spring of this storey's law (raises StructureParameterError for a non-physical one)."""
        if not self.mass > 0.0:
            raise StructureParameterError(f'mass must be > 0 kg, got {self.mass}')
        if not self.stiffness > 0.0:
            raise StructureParameterError(f'stiffness must be > 0 N/m, got {self.stiffness}')
        if not self.damping >= 0.0:
            raise StructureParameterError(f'damping must be >= 0 N s/m, got {self.damping}')
        if self.law == 'linear':
            return LinearSpring(self.stiffness)
        if self.law == 'bilinear':
            return bilinear_spring(self.stiffness, self.alpha, self.yield_drift)
        if self.law == 'trilinear':
            return trilinear_spring(TrilinearParameters(self.stiffness, self.delta11, self.delta12, self.r11,
                                                        self.r12))
        if self.law == 'bouc_wen':
            return BoucWenSpring(self.stiffness, self.alpha, self.yield_drift, self.n, self.beta, self.gamma)
        raise StructureParameterError(f'law must be one of {", ".join(LAWS)}, got {self.law!r}')


@dataclass(frozen=True)
class ShearBuildingParameters:
    """An n-storey shear building (storeys bottom up).

    Attributes
    ----------
    storeys : tuple of Storey
        Bottom up, at least one.
    damping : str
        ``storey``: each storey's dashpot; ``rayleigh``: ``C = a0 M + a1 K`` giving ``rayleigh_ratios`` in the
        modes ``rayleigh_modes``.
    rayleigh_modes : tuple of int
        The two modes (1-based) of the Rayleigh damping (a one-storey building uses its only mode for both and
        stiffness-proportional damping).
    rayleigh_ratios : tuple of float
        Their damping ratios, in [0, 1).
    """

    storeys: tuple[Storey, ...]
    damping: str = 'storey'
    rayleigh_modes: tuple[int, int] = (1, 2)
    rayleigh_ratios: tuple[float, float] = (0.02, 0.02)

    def validate(self) -> None:
        """Raise StructureParameterError naming the storey and the quantity."""
        if not self.storeys:
            raise StructureParameterError('a shear building needs at least one storey')
        for i, s in enumerate(self.storeys, 1):
            try:
                s.make_spring()
            except StructureParameterError as err:
                raise StructureParameterError(f'storey {i}: {err}') from err
        if self.damping not in ('storey', 'rayleigh'):
            raise StructureParameterError(f"damping must be 'storey' or 'rayleigh', got {self.damping!r}")
        if self.damping == 'rayleigh':
            n = len(self.storeys)
            for mode in self.rayleigh_modes:
                if not 1 <= mode <= max(n, 1):
                    raise StructureParameterError(f'Rayleigh mode {mode} is not one of the {n} modes')
            for ratio in self.rayleigh_ratios:
                if not 0.0 <= ratio < 1.0:
                    raise StructureParameterError(f'Rayleigh damping ratios must be in [0, 1), got {ratio}')
            if n > 1 and self.rayleigh_modes[0] == self.rayleigh_modes[1]:
                raise StructureParameterError('the two Rayleigh modes must differ')

    @property
    def n(self) -> int:
        """Number of storeys."""
        return len(self.storeys)

    @property
    def mass(self) -> float:
        """Total mass [kg]."""
        return sum(s.mass for s in self.storeys)

    def incidence(self) -> np.ndarray:
        """``T`` (n, n): column ``i`` puts storey ``i``'s force on floor ``i`` and, reversed, on floor ``i - 1``."""
        n = self.n
        t = np.eye(n)
        for i in range(1, n):
            t[i - 1, i] = -1.0
        return t

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``M``, ``C``, ``K`` (n, n) in the relative displacements, with the initial stiffnesses."""
        t = self.incidence()
        m = np.diag([s.mass for s in self.storeys])
        k = t @ np.diag([s.stiffness for s in self.storeys]) @ t.T
        if self.damping == 'storey':
            c = t @ np.diag([s.damping for s in self.storeys]) @ t.T
        else:
            a0, a1 = self.rayleigh_coefficients()
            c = a0 * m + a1 * k
        return m, c, k

    def modes(self) -> tuple[np.ndarray, np.ndarray]:
        """Elastic natural frequencies [Hz] (ascending) and mass-normalised mode shapes (columns)."""
        t = self.incidence()
        m = np.diag([s.mass for s in self.storeys])
        k = t @ np.diag([s.stiffness for s in self.storeys]) @ t.T
        from scipy.linalg import eigh      # here: only a shear building's modes need it, not every command's start
        w2, phi = eigh(k, m)
        return np.sqrt(w2) / (2.0 * math.pi), phi

    def rayleigh_coefficients(self) -> tuple[float, float]:
        """``a0``, ``a1`` of ``C = a0 M + a1 K`` giving ``rayleigh_ratios`` in ``rayleigh_modes``."""
        f, _ = self.modes()
        if self.n == 1:
            return 0.0, 2.0 * self.rayleigh_ratios[0] / (2.0 * math.pi * f[0])
        wi, wj = (2.0 * math.pi * f[m - 1] for m in self.rayleigh_modes)
        zi, zj = self.rayleigh_ratios
        a0, a1 = np.linalg.solve([[1.0 / (2.0 * wi), wi / 2.0], [1.0 / (2.0 * wj), wj / 2.0]], [zi, zj])
        return float(a0), float(a1)

    def modal_damping_ratios(self) -> np.ndarray:
        """The damping ratio of every elastic mode (the diagonal of ``Phi^T C Phi / (2 w)``)."""
        f, phi = self.modes()
        _, c, _ = self.matrices()
        return np.diag(phi.T @ c @ phi) / (2.0 * 2.0 * math.pi * f)

    def linearization(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``M``, ``C``, ``K`` (n + 1, n + 1) over ``[y0, x_1 .. x_n]``: the initial-stiffness linear structure on
        its base, as the controller's model (Eq. 13) couples it to the table (the base carries no mass here)."""
        m, c, k = self.matrices()
        n = self.n
        lift = np.hstack([-np.ones((n, 1)), np.eye(n)])       # r = lift @ [y0, x]
        mass = np.zeros((n + 1, n + 1))
        mass[1:, 1:] = m
        return mass, lift.T @ c @ lift, lift.T @ k @ lift


class ShearBuilding:
    """The shear building of :class:`ShearBuildingParameters` driven by the table, one step per :meth:`step`.

    Parameters
    ----------
    params : ShearBuildingParameters
        The building.
    dt : float
        Step [s].
    substeps : int
        Sub-steps of a step in which a storey yields.
    """

    def __init__(self, params: ShearBuildingParameters, dt: float, substeps: int = 10) -> None:
        params.validate()
        self.params = params
        n = params.n
        m, c, k = params.matrices()
        t = params.incidence()
        minv = np.diag(1.0 / np.diag(m))
        ones = np.ones((n, 1))
        # states x = [x_1..x_n, v_1..v_n] (absolute), inputs u = [y0, v0]:
        # x'' = -M^-1 (C (v - 1 v0) + K (x - 1 y0) + T q)
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ c]])
        b = np.block([[np.zeros((n, 2))], [minv @ k @ ones, minv @ c @ ones]])
        e = np.vstack([np.zeros((n, n)), -minv @ t])
        c_delta = np.hstack([t.T, np.zeros((n, n))])
        d_delta = np.zeros((n, 2))
        d_delta[0, 0] = -1.0
        self._springs = [s.make_spring() for s in params.storeys]
        self._integrator = MultiSpringIntegrator(a, b, e, c_delta, d_delta, self._springs, dt, substeps)
        self._m, self._c, self._k, self._t = np.diag(m).copy(), c, k, t
        self._minv = np.diag(minv)
        self._ones = ones[:, 0]
        self._u = np.zeros(2)
        self._tail = np.triu(np.ones((n, n)))     # V_i = sum_{j >= i} of the floors' inertia forces

    @property
    def mass(self) -> float:
        return self.params.mass

    @property
    def storeys(self) -> int:
        return self.params.n

    @property
    def yielded_steps(self) -> int:
        return self._integrator.yielded_steps

    def reset(self) -> None:
        self._integrator.reset()
        self._u = np.zeros(2)

    def close(self) -> None:
        pass

    def step(self, table_displacement: float, table_velocity: float,
             table_acceleration: float = 0.0) -> StructureResponse:
        """Advance one step (the acceleration is not needed: the table motion ramps over the step)."""
        u = np.array([table_displacement, table_velocity])
        x = self._integrator.step(u, self._u)
        self._u = u
        n = self.params.n
        r, rv = x[:n] - table_displacement, x[n:] - table_velocity
        q = self._integrator.excess()
        inertia = self._c @ rv + self._k @ r + self._t @ q           # = -M a, the floors' inertia forces
        shears = self._tail @ inertia
        drifts = self._t.T @ r
        fk1 = self._springs[0].stiffness * drifts[0] + q[0]
        return StructureResponse(float(shears[0]), float(drifts[0]), float(fk1), tuple(drifts.tolist()),
                                 tuple(shears.tolist()), tuple((-inertia * self._minv).tolist()))
