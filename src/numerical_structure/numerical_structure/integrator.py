"""Exact-hold integrator for linear dynamics with one hysteretic spring.

The systems of this project (table, table with structure, structure alone) are linear except for the spring's
excess force ``q = f_k - k1 delta`` (see :mod:`numerical_structure.springs`)::

    x' = A x + B u + e q,        delta = c . x + d . u

With the inputs ``u`` held over a step (the 1 ms hold of the control system), the linear part is discretised
exactly (zero-order hold, ``scipy.signal.cont2discrete``). ``q`` is constant while no element of the spring yields,
so such a step is exact too. A step in which an element yields is redone in ``substeps`` sub-steps with ``q``
updated after each (first-order operator splitting); ``test_integrator`` shows the sub-step convergence.
"""

from __future__ import annotations

from collections.abc import Sequence
from operator import mul

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import cont2discrete

from numerical_structure.errors import StructureParameterError
from numerical_structure.springs import RestoringForce


def _rows(ad: np.ndarray, bd: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(v) for v in row) for row in np.hstack([ad, bd]))


class HoldIntegrator:
    """Advance ``x' = A x + B u + e q`` over steps of ``dt`` with ``u`` held (see module docstring).

    Parameters
    ----------
    a : array_like, (n, n)
        State matrix.
    b : array_like, (n, m)
        Input matrix of the held inputs ``u``.
    dt : float
        Step [s].
    spring : RestoringForce, optional
        Hysteretic spring; without it the system is linear and every step is exact.
    e : array_like, (n,), optional
        Column through which the excess force ``q`` enters (required with ``spring``).
    c_delta : array_like, (n,), optional
        Drift ``delta = c_delta . x + d_delta . u``.
    d_delta : array_like, (m,), optional
        Input part of the drift (for a drift relative to an input, e.g. table displacement).
    substeps : int
        Sub-steps of a step in which the spring yields.
    """

    def __init__(self, a: ArrayLike, b: ArrayLike, dt: float, spring: RestoringForce | None = None,
                 e: ArrayLike | None = None, c_delta: ArrayLike | None = None,
                 d_delta: ArrayLike | None = None, substeps: int = 10) -> None:
        a = np.atleast_2d(np.asarray(a, dtype=float))
        b = np.asarray(b, dtype=float).reshape(a.shape[0], -1)
        n, m = b.shape
        if not dt > 0.0:
            raise StructureParameterError(f'dt must be > 0 s, got {dt}')
        if substeps < 1:
            raise StructureParameterError(f'substeps must be >= 1, got {substeps}')
        if spring is not None:
            if e is None or c_delta is None:
                raise StructureParameterError('a spring needs the force column e and the drift row c_delta')
            e = np.asarray(e, dtype=float).reshape(n, 1)
        else:
            e = np.zeros((n, 1))
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.n_states = n
        self.n_inputs = m
        self.spring = spring
        bq = np.hstack([b, e])
        ad, bd, *_ = cont2discrete((a, bq, np.eye(n), np.zeros((n, m + 1))), dt, method='zoh')
        ads, bds, *_ = cont2discrete((a, bq, np.eye(n), np.zeros((n, m + 1))), dt / substeps, method='zoh')
        self._full = _rows(ad, bd)
        self._sub = _rows(ads, bds)
        self._c = tuple(float(v) for v in (np.zeros(n) if c_delta is None else np.asarray(c_delta, float)))
        self._d = tuple(float(v) for v in (np.zeros(m) if d_delta is None else np.asarray(d_delta, float)))
        self.x: list[float] = [0.0] * n
        self.yielded_steps = 0

    def reset(self) -> None:
        """Zero the state and the spring."""
        self.x = [0.0] * self.n_states
        self.yielded_steps = 0
        if self.spring is not None:
            self.spring.reset()

    def drift(self, u: Sequence[float]) -> float:
        """Drift ``c_delta . x + d_delta . u`` for the current state."""
        return sum(map(mul, self._c, self.x)) + sum(map(mul, self._d, u))

    def step(self, u: Sequence[float], u_start: Sequence[float] | None = None) -> list[float]:
        """Advance one step ``dt``; return the new state (also in ``self.x``).

        Parameters
        ----------
        u : sequence of float
            Inputs at the end of the step, held over the step when ``u_start`` is None.
        u_start : sequence of float, optional
            Inputs at the start of the step: the inputs then ramp linearly from ``u_start`` to ``u``. A step
            is integrated with its mid-step inputs and sub-steps with theirs; the drift always uses the inputs
            at the instant it is evaluated, so sub-steps converge.
        """
        if u_start is None:
            u_mid = list(u)
        else:
            u_mid = [0.5 * (a + b) for a, b in zip(u_start, u)]
        spring = self.spring
        if spring is None:
            v = self.x + u_mid
            v.append(0.0)
            self.x = [sum(map(mul, row, v)) for row in self._full]
            return self.x
        q = spring.excess()
        v = self.x + u_mid
        v.append(q)
        x_new = [sum(map(mul, row, v)) for row in self._full]
        delta = sum(map(mul, self._c, x_new)) + sum(map(mul, self._d, u))
        if spring.stays_elastic(delta):
            spring.update(delta)
            self.x = x_new
            return x_new
        self.yielded_steps += 1
        x = self.x
        n = self.substeps
        start = list(u) if u_start is None else list(u_start)
        end = list(u)
        for i in range(n):
            mid_w = (i + 0.5) / n
            end_w = (i + 1.0) / n
            v = x + [a + mid_w * (b - a) for a, b in zip(start, end)]
            v.append(q)
            x = [sum(map(mul, row, v)) for row in self._sub]
            u_i = [a + end_w * (b - a) for a, b in zip(start, end)]
            spring.update(sum(map(mul, self._c, x)) + sum(map(mul, self._d, u_i)))
            q = spring.excess()
        self.x = x
        return x
