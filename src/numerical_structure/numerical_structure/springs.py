"""Restoring-force laws f_k(delta) of the structure (paper Eq. 11).

A spring is a stateful object driven by the drift ``delta = y1 - y0``. Every law here is written as

    f_k = k1 * delta + q,

with ``k1`` the initial (elastic) stiffness and ``q`` the *excess* force, zero while the spring has never yielded.
Integrators keep ``k1 * delta`` in their linear (exactly discretised) part and add ``q`` as a force that is
constant while the spring stays elastic, so elastic steps are integrated exactly and only steps in which an
element yields need sub-steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from numerical_structure.errors import StructureParameterError
from shake_table_graph.schema import param
from shake_table_paper.values import DELTA11, DELTA12, R11, R12, STRUCTURE_K1


@dataclass(frozen=True)
class SpringKernelState:
    """A spring law and its state as its compiled step takes them (``springs_kernel.h``)."""

    law: str                      # 'linear' or 'parallel' (ParallelElastoPlasticSpring)
    k1: float                     # initial stiffness [N/m]
    k_lin: float                  # the branch that never yields [N/m]
    weights: tuple[float, ...]    # the elements' stiffnesses w_l [N/m]
    limits: tuple[float, ...]     # their elastic limits [m]
    z: tuple[float, ...]          # their displacements z_l [m]
    delta: float                  # the drift of the last update [m]
    q: float                      # the excess force f_k - k1 delta [N]


class RestoringForce(Protocol):
    """Interface of a restoring-force law. ``update`` commits; the other methods do not change the state."""

    @property
    def stiffness(self) -> float:
        """Initial tangent stiffness k1 [N/m]."""
        ...

    def excess(self) -> float:
        """Current ``f_k - k1 * delta`` [N]."""
        ...

    def stays_elastic(self, delta: float) -> bool:
        """True when moving to ``delta`` yields no element (so ``excess`` would not change)."""
        ...

    def update(self, delta: float) -> float:
        """Move to drift ``delta`` [m], commit the internal state and return f_k [N]."""
        ...

    def reset(self) -> None:
        """Return to the virgin, unloaded state."""
        ...

    def kernel_state(self) -> SpringKernelState | None:
        """The law and its state as its compiled step takes them (``springs_kernel.h``), or None when it has no
        compiled form."""
        ...


class LinearSpring:
    """Linear spring ``f_k = k1 * delta``."""

    def __init__(self, stiffness: float) -> None:
        if not stiffness > 0.0:
            raise StructureParameterError(f'stiffness k1 must be > 0 N/m, got {stiffness}')
        self._k = float(stiffness)

    @property
    def stiffness(self) -> float:
        return self._k

    def excess(self) -> float:
        return 0.0

    def stays_elastic(self, delta: float) -> bool:
        return True

    def update(self, delta: float) -> float:
        return self._k * delta

    def reset(self) -> None:
        pass

    def kernel_state(self) -> SpringKernelState:
        return SpringKernelState(law='linear', k1=self._k, k_lin=self._k, weights=(), limits=(), z=(), delta=0.0,
                                 q=0.0)


class ParallelElastoPlasticSpring:
    """Linear spring in parallel with elastic-perfectly-plastic elements (an Iwan-type model).

    ``f_k = k_lin * delta + sum_l w_l * z_l`` where each ``z_l`` follows delta with slope one until it reaches
    ``+-limit_l`` and then stays there until delta reverses (paper Eq. 11, the chi-function rate law, integrated
    exactly for a monotone increment by clipping).

    Parameters
    ----------
    linear_stiffness : float
        Stiffness of the branch that never yields, k_lin >= 0 [N/m].
    elements : sequence of (weight, limit)
        Stiffness w_l > 0 [N/m] and elastic limit limit_l > 0 [m] of each elastic-perfectly-plastic element.
    """

    def __init__(self, linear_stiffness: float, elements: list[tuple[float, float]]) -> None:
        if linear_stiffness < 0.0:
            raise StructureParameterError(f'linear stiffness must be >= 0 N/m, got {linear_stiffness}')
        for weight, limit in elements:
            if not weight > 0.0 or not limit > 0.0:
                raise StructureParameterError(
                    f'each element needs weight > 0 N/m and limit > 0 m, got ({weight}, {limit})')
        self._k_lin = float(linear_stiffness)
        self._weights = tuple(float(w) for w, _ in elements)
        self._limits = tuple(float(lim) for _, lim in elements)
        self._k1 = self._k_lin + sum(self._weights)
        if not self._k1 > 0.0:
            raise StructureParameterError('the spring has no stiffness')
        self._z = [0.0] * len(self._weights)
        self._delta = 0.0
        self._q = 0.0

    @property
    def stiffness(self) -> float:
        return self._k1

    @property
    def internal_variables(self) -> tuple[float, ...]:
        """The element displacements z_l [m]."""
        return tuple(self._z)

    def excess(self) -> float:
        # Kept from the last update: the integrators ask for it two or three times a step.
        return self._q

    def stays_elastic(self, delta: float) -> bool:
        inc = delta - self._delta
        for z, lim in zip(self._z, self._limits):
            if not -lim <= z + inc <= lim:
                return False
        return True

    def update(self, delta: float) -> float:
        inc = delta - self._delta
        z = self._z
        force = self._k_lin * delta
        q = 0.0
        for i, (w, lim) in enumerate(zip(self._weights, self._limits)):
            zi = z[i] + inc
            if zi > lim:
                zi = lim
            elif zi < -lim:
                zi = -lim
            z[i] = zi
            force += w * zi
            q += w * (zi - delta)
        self._delta = delta
        self._q = q
        return force

    def reset(self) -> None:
        self._z = [0.0] * len(self._weights)
        self._delta = 0.0
        self._q = 0.0

    def kernel_state(self) -> SpringKernelState:
        return SpringKernelState(law='parallel', k1=self._k1, k_lin=self._k_lin, weights=self._weights,
                                 limits=self._limits, z=tuple(self._z), delta=self._delta, q=self._q)


@dataclass(frozen=True)
class TrilinearParameters:
    """Parameters of the nonlinear spring of paper Eq. 11 (defaults: paper Section 3.1)."""

    k1: float = STRUCTURE_K1     # initial stiffness [N/m] (set from StructureParameters.k1)
    delta11: float = param(DELTA11, 'first elastic limit of Eq. 11', 'm', 1e-6, 10.0)
    delta12: float = param(DELTA12, 'second elastic limit of Eq. 11', 'm', 1e-6, 10.0)
    r11: float = param(R11, 'stiffness ratio after the first limit of Eq. 11', '-', 0.0, 1.0)
    r12: float = param(R12, 'stiffness ratio after the second limit of Eq. 11', '-', 0.0, 1.0)

    def validate(self) -> None:
        """Raise StructureParameterError unless 0 < delta11 < delta12 and 1 > r11 > r12 >= 0."""
        if not self.k1 > 0.0:
            raise StructureParameterError(f'k1 must be > 0 N/m, got {self.k1}')
        if not 0.0 < self.delta11 < self.delta12:
            raise StructureParameterError(
                f'elastic limits must satisfy 0 < delta11 < delta12, got {self.delta11}, {self.delta12}')
        if not 1.0 > self.r11 > self.r12 >= 0.0:
            raise StructureParameterError(
                f'stiffness ratios must satisfy 1 > r11 > r12 >= 0, got r11={self.r11}, r12={self.r12}')


def trilinear_spring(p: TrilinearParameters) -> ParallelElastoPlasticSpring:
    """The spring of paper Eq. 11: ``r12 k1 d + (1 - r11) k1 z11 + (r11 - r12) k1 z12``.

    Its backbone has slopes k1, r11 k1 and r12 k1, with corners at delta11 and delta12; it unloads with k1.
    """
    p.validate()
    return ParallelElastoPlasticSpring(
        p.r12 * p.k1, [((1.0 - p.r11) * p.k1, p.delta11), ((p.r11 - p.r12) * p.k1, p.delta12)])


def _check_yielding(k1: float, alpha: float, yield_drift: float) -> None:
    """Raise StructureParameterError unless k1 > 0, 0 <= alpha < 1 and yield_drift > 0."""
    if not k1 > 0.0:
        raise StructureParameterError(f'stiffness must be > 0 N/m, got {k1}')
    if not 0.0 <= alpha < 1.0:
        raise StructureParameterError(f'post-yield stiffness ratio alpha must be in [0, 1), got {alpha}')
    if not yield_drift > 0.0:
        raise StructureParameterError(f'yield drift must be > 0 m, got {yield_drift}')


def bilinear_spring(k1: float, alpha: float, yield_drift: float) -> ParallelElastoPlasticSpring:
    """Bilinear kinematic-hardening spring: slope ``k1`` up to ``yield_drift``, then ``alpha k1``.

    The same law as OpenSees' ``Steel01`` without isotropic hardening, and as ``Parallel(Elastic(alpha k1),
    ElasticPP((1 - alpha) k1, yield_drift))``.
    """
    _check_yielding(k1, alpha, yield_drift)
    return ParallelElastoPlasticSpring(alpha * k1, [((1.0 - alpha) * k1, yield_drift)])


class BoucWenSpring:
    """Bouc-Wen smooth hysteresis ``f_k = alpha k1 delta + (1 - alpha) k1 z``.

    The hysteretic displacement follows ``dz = [1 - |z / dy|^n (beta sgn(d delta z) + gamma)] d delta`` (the normalised
    form: with ``beta + gamma = 1`` ``z`` saturates at the yield drift ``dy``). It is rate independent, so an
    increment of drift is integrated in drift (classical 4th-order Runge-Kutta, sub-increments of at most dy / 20).
    Dissipation is >= 0 for ``beta >= |gamma|`` (checked).

    Parameters
    ----------
    k1 : float
        Initial stiffness [N/m].
    alpha : float
        Post-yield stiffness ratio, in [0, 1).
    yield_drift : float
        ``dy`` [m].
    n : float
        Sharpness of the transition, >= 1.
    beta, gamma : float
        Shape of the loops; ``beta + gamma = 1`` and ``beta >= |gamma|``.
    """

    def __init__(self, k1: float, alpha: float, yield_drift: float, n: float = 2.0, beta: float = 0.5,
                 gamma: float = 0.5) -> None:
        _check_yielding(k1, alpha, yield_drift)
        if not n >= 1.0:
            raise StructureParameterError(f'Bouc-Wen exponent n must be >= 1, got {n}')
        if not (abs(beta + gamma - 1.0) < 1e-9 and beta >= abs(gamma)):
            raise StructureParameterError(
                f'Bouc-Wen needs beta + gamma = 1 and beta >= |gamma| (dissipation >= 0), got beta={beta}, '
                f'gamma={gamma}')
        self._k1 = float(k1)
        self._alpha = float(alpha)
        self._dy = float(yield_drift)
        self._n = float(n)
        self._beta = float(beta)
        self._gamma = float(gamma)
        self._delta = 0.0
        self._z = 0.0
        self._q = 0.0

    @property
    def stiffness(self) -> float:
        return self._k1

    @property
    def hysteretic_displacement(self) -> float:
        """z [m]."""
        return self._z

    def excess(self) -> float:
        return self._q

    def stays_elastic(self, delta: float) -> bool:
        # Smooth law: every increment changes z - delta; only a step that does not move is exact without sub-steps.
        return delta == self._delta

    def _rate(self, z: float, sign: float) -> float:
        r = abs(z) / self._dy
        return 1.0 - r ** self._n * (self._beta * (1.0 if sign * z > 0.0 else -1.0) + self._gamma)

    def update(self, delta: float) -> float:
        inc = delta - self._delta
        if inc != 0.0:
            pieces = max(1, math.ceil(abs(inc) / (0.05 * self._dy)))
            h = inc / pieces
            z = self._z
            rate = self._rate
            for _ in range(pieces):
                k1 = rate(z, h)
                k2 = rate(z + 0.5 * h * k1, h)
                k3 = rate(z + 0.5 * h * k2, h)
                k4 = rate(z + h * k3, h)
                z += h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
            self._z = z
            self._delta = delta
            self._q = (1.0 - self._alpha) * self._k1 * (z - delta)
        return self._k1 * delta + self._q

    def reset(self) -> None:
        self._delta = 0.0
        self._z = 0.0
        self._q = 0.0

    def kernel_state(self) -> None:
        return None           # the Runge-Kutta of the law is not in the compiled loop
