"""Exact-hold integrator for linear dynamics with one hysteretic spring.

The systems of this project (table, table with structure, structure alone) are linear except for the spring's
excess force ``q = f_k - k1 delta`` (see :mod:`numerical_structure.springs`)::

    x' = A x + B u + e q,        delta = c . x + d . u

With the inputs ``u`` held over a step (the 1 ms hold of the control system), the linear part is discretised
exactly (zero-order hold, ``discrete_time.hold.zoh``). ``q`` is constant while no element of the spring yields,
so such a step is exact too. A step in which an element yields is redone in ``substeps`` sub-steps with ``q``
updated after each (first-order operator splitting); ``test_integrator`` shows the sub-step convergence.

The sub-steps are linear in the state at the start of the step, the inputs at its start and end, and the
excess forces ``q_0 .. q_{N-1}`` of the sub-steps. Their composition is precomputed: the drift at the end of
sub-step ``i`` is one row times ``[x, u_start, u_end]`` plus the convolution of ``q`` with the drift's impulse
response ``h_k = c A_s^k e_s``, and the state at the end of the step is one matrix times ``[x, u_start, u_end,
q_0 .. q_{N-1}]``. Only the spring is then evaluated per sub-step (3x faster than stepping the state ten times).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from operator import mul

import numpy as np
from numpy.typing import ArrayLike

from discrete_time.hold import zoh
from numerical_structure.errors import StructureParameterError
from numerical_structure.springs import RestoringForce, SpringKernelState


def ordered_dot(a: Sequence[float], b: Sequence[float]) -> float:
    """``a . b`` added in order, one product after another from 0.0: the sum the compiled step makes
    (``integrator_kernel.h``), so the two agree to the last bit on every interpreter."""
    s = 0.0
    for x, y in zip(a, b):
        s += x * y
    return s


def _dot_311(a: Sequence[float], b: Sequence[float]) -> float:
    return sum(map(mul, a, b))


#: The dot product of the cores. CPython 3.11's ``sum()`` of floats adds in order - the same bits as
#: :func:`ordered_dot`, a third faster there (351 against 460 ns for 8 terms); 3.12 made it compensated (7528 of
#: 20000 random 3-12-term dot products differ from in-order addition), and there the loop costs the same as
#: ``sum`` (488 against 482 ns). docs/performance.md "The same bits on every interpreter".
dot = _dot_311 if sys.version_info < (3, 12) else ordered_dot


@dataclass(frozen=True)
class HoldIntegratorKernelState:
    """A :class:`HoldIntegrator`'s rows and state as its compiled step takes them (``integrator_kernel.h``); the
    matrices flattened by rows."""

    n_states: int
    n_inputs: int
    substeps: int
    full_rows: tuple[float, ...]           # n x (n + m + 1): x_new = rows . [x, u_mid, q]
    held_drift_row: tuple[float, ...]      # n + m + 1: the drift at the end of a held step
    c_delta: tuple[float, ...]             # n
    d_delta: tuple[float, ...]             # m
    substep_drift_rows: tuple[float, ...]  # substeps x (n + 2 m)
    impulse_response: tuple[float, ...]    # substeps, descending (h_{N-1} .. h_0)
    end_rows: tuple[float, ...]            # n x (n + 2 m + substeps)
    x: tuple[float, ...]                   # the state
    yielded_steps: int
    spring: SpringKernelState | None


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
        ad, bd = zoh(a, bq, dt)
        ads, bds = zoh(a, bq, dt / substeps)
        self._full = _rows(ad, bd)
        self._sub = _rows(ads, bds)
        self._c = tuple(float(v) for v in (np.zeros(n) if c_delta is None else np.asarray(c_delta, float)))
        self._d = tuple(float(v) for v in (np.zeros(m) if d_delta is None else np.asarray(d_delta, float)))
        # With the inputs held, the drift at the end of a full step is one row times [x, u, q].
        self._delta_held = tuple(float(v) for v in np.asarray(self._c) @ np.hstack([ad, bd])
                                 + np.concatenate([np.zeros(n), self._d, [0.0]]))
        self._delta_rows, self._h_desc, self._end_rows = _composed_substeps(
            ads, bds[:, :m], bds[:, m], np.asarray(self._c), np.asarray(self._d), self.substeps)
        self.x: list[float] = [0.0] * n
        self.yielded_steps = 0

    def reset(self) -> None:
        """Zero the state and the spring."""
        self.x = [0.0] * self.n_states
        self.yielded_steps = 0
        if self.spring is not None:
            self.spring.reset()

    def kernel_state(self) -> HoldIntegratorKernelState | None:
        """The integrator's rows and state as its compiled step takes them (``integrator_kernel.h``); None when its
        spring has no compiled form."""
        spring = None
        if self.spring is not None:
            spring = self.spring.kernel_state()
            if spring is None:
                return None
        flat = lambda rows: tuple(v for row in rows for v in row)   # noqa: E731
        return HoldIntegratorKernelState(
            n_states=self.n_states, n_inputs=self.n_inputs, substeps=self.substeps, full_rows=flat(self._full),
            held_drift_row=self._delta_held, c_delta=self._c, d_delta=self._d,
            substep_drift_rows=flat(self._delta_rows), impulse_response=self._h_desc, end_rows=flat(self._end_rows),
            x=tuple(self.x), yielded_steps=self.yielded_steps, spring=spring)

    def drift(self, u: Sequence[float]) -> float:
        """Drift ``c_delta . x + d_delta . u`` for the current state."""
        return dot(self._c, self.x) + dot(self._d, u)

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
            self.x = [dot(row, v) for row in self._full]
            return self.x
        q = spring.excess()
        v = self.x + u_mid
        v.append(q)
        x_new = [dot(row, v) for row in self._full]
        if u_start is None:
            delta = dot(self._delta_held, v)
        else:
            delta = dot(self._c, x_new) + dot(self._d, u)
        if spring.stays_elastic(delta):
            spring.update(delta)
            self.x = x_new
            return x_new
        self.yielded_steps += 1
        start = list(u) if u_start is None else list(u_start)
        w = self.x + start + list(u)
        h_desc = self._h_desc
        last = len(h_desc) - 1
        qs = [q]
        for i, row in enumerate(self._delta_rows):
            # drift at the end of sub-step i + 1: the free response plus h * q over the sub-steps so far
            spring.update(dot(row, w) + dot(h_desc[last - i:], qs))
            qs.append(spring.excess())
        w += qs[:-1]
        self.x = [dot(row, w) for row in self._end_rows]
        return self.x


def _composed_substeps(a: np.ndarray, b: np.ndarray, e: np.ndarray, c: np.ndarray, d: np.ndarray, n: int):
    """Rows of the ``n`` sub-steps composed (module docstring).

    Sub-step ``i`` (1-based) advances ``x_i = a x_{i-1} + b u((i - 1/2) / n) + e q_{i-1}`` with the inputs ramping
    from ``u_start`` to ``u_end``; its drift is ``c x_i + d u(i / n)``. With ``x_i = X_i x + S_i u_start + E_i u_end
    + sum_j a^(i-1-j) e q_j``: the drift rows ``[c X_i, c S_i + d (1 - i/n), c E_i + d i/n]``, the impulse
    response ``h_k = c a^k e`` in descending order ``(h_{n-1} .. h_0)``, and the end rows
    ``[X_n, S_n, E_n, a^(n-1) e .. a^0 e]``.
    """
    ns = a.shape[0]
    x_i, s_i, e_i = np.eye(ns), np.zeros_like(b), np.zeros_like(b)
    delta_rows = []
    for i in range(1, n + 1):
        mid = (i - 0.5) / n
        x_i, s_i, e_i = a @ x_i, a @ s_i + (1.0 - mid) * b, a @ e_i + mid * b
        end = i / n
        delta_rows.append(tuple(float(v) for v in np.concatenate([c @ x_i, c @ s_i + (1.0 - end) * d,
                                                                   c @ e_i + end * d])))
    powers = [e]
    for _ in range(n - 1):
        powers.append(a @ powers[-1])
    h_desc = tuple(float(c @ p) for p in reversed(powers))
    q_cols = np.column_stack(list(reversed(powers)))          # column j: a^(n-1-j) e, the weight of q_j
    end_rows = _rows(np.hstack([x_i, s_i, e_i]), q_cols)
    return tuple(delta_rows), h_desc, end_rows


class MultiSpringIntegrator:
    """Advance ``x' = A x + B u + E q`` with several hysteretic springs, the inputs ramping over each step.

    The generalisation of :class:`HoldIntegrator` to ``s`` springs (a shear building's storeys): spring ``j`` has
    the drift ``delta_j = C_j . x + D_j . u`` and the excess force ``q_j`` entering through column ``j`` of ``E``.
    A step in which every spring stays elastic is exact (zero-order hold of the mid-step inputs and of ``q``);
    a step in which one yields is redone in ``substeps`` sub-steps, the drifts evaluated with the inputs at the
    end of each sub-step and every ``q_j`` updated after it (the same first-order splitting as the SDOF's).

    Parameters
    ----------
    a, b, e, c_delta, d_delta : array_like
        ``A`` (n, n), ``B`` (n, m), ``E`` (n, s), ``C`` (s, n), ``D`` (s, m).
    springs : sequence of RestoringForce
        One per column of ``E``.
    dt : float
        Step [s].
    substeps : int
        Sub-steps of a step in which a spring yields.
    """

    def __init__(self, a: ArrayLike, b: ArrayLike, e: ArrayLike, c_delta: ArrayLike, d_delta: ArrayLike,
                 springs: Sequence[RestoringForce], dt: float, substeps: int = 10) -> None:
        a = np.atleast_2d(np.asarray(a, dtype=float))
        n = a.shape[0]
        b = np.asarray(b, dtype=float).reshape(n, -1)
        e = np.asarray(e, dtype=float).reshape(n, -1)
        if e.shape[1] != len(springs):
            raise StructureParameterError(f'{len(springs)} springs for {e.shape[1]} force columns')
        if not dt > 0.0:
            raise StructureParameterError(f'dt must be > 0 s, got {dt}')
        if substeps < 1:
            raise StructureParameterError(f'substeps must be >= 1, got {substeps}')
        m = b.shape[1]
        self.n_states, self.n_inputs = n, m
        self.springs = list(springs)
        self.substeps = int(substeps)
        bq = np.hstack([b, e])
        ad, bd = zoh(a, bq, dt)
        ads, bds = zoh(a, bq, dt / substeps)
        self._full = np.hstack([ad, bd])          # x_new = full @ [x, u_mid, q]
        self._sub = np.hstack([ads, bds])
        self._c = np.asarray(c_delta, dtype=float).reshape(len(springs), n)
        self._d = np.asarray(d_delta, dtype=float).reshape(len(springs), m)
        self.x = np.zeros(n)
        self.yielded_steps = 0

    def reset(self) -> None:
        """Zero the state and the springs."""
        self.x = np.zeros(self.n_states)
        self.yielded_steps = 0
        for spring in self.springs:
            spring.reset()

    def excess(self) -> np.ndarray:
        """The springs' excess forces ``q`` now [N]."""
        return np.array([s.excess() for s in self.springs])

    def step(self, u: Sequence[float], u_start: Sequence[float]) -> np.ndarray:
        """Advance one step, the inputs ramping from ``u_start`` to ``u``; return the new state (also ``self.x``)."""
        u = np.asarray(u, dtype=float)
        u0 = np.asarray(u_start, dtype=float)
        springs = self.springs
        q = self.excess()
        x_new = self._full @ np.concatenate([self.x, 0.5 * (u0 + u), q])
        deltas = self._c @ x_new + self._d @ u
        if all(s.stays_elastic(d) for s, d in zip(springs, deltas.tolist())):
            for s, d in zip(springs, deltas.tolist()):
                s.update(d)
            self.x = x_new
            return x_new
        self.yielded_steps += 1
        x = self.x
        n = self.substeps
        du = u - u0
        for i in range(1, n + 1):
            x = self._sub @ np.concatenate([x, u0 + (i - 0.5) / n * du, q])
            deltas = self._c @ x + self._d @ (u0 + i / n * du)
            for s, d in zip(springs, deltas.tolist()):
                s.update(d)
            q = self.excess()
        self.x = x
        return x
