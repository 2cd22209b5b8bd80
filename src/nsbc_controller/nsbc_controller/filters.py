"""Causal discrete filters run one sample at a time."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from nsbc_controller.errors import ModelParameterError


@dataclass(frozen=True)
class FilterKernelState:
    """A :class:`DiscreteFilter` as its compiled step takes it (``filters_kernel.h``)."""

    b: tuple[float, ...]      # numerator, normalised by a[0]
    a: tuple[float, ...]      # denominator, a[0] = 1
    z: tuple[float, ...]      # the state of the transposed direct form II, len(b) - 1


class DiscreteFilter:
    """Rational filter ``B(z^-1) / A(z^-1)`` in transposed direct form II, one sample per :meth:`step`.

    Plain Python floats: for the orders used here (<= 8) this is several times faster per sample than
    ``scipy.signal.lfilter`` called on one sample, and it keeps its state between calls.

    Parameters
    ----------
    b, a : sequence of float
        Numerator and denominator coefficients in ascending powers of ``z^-1``; ``a[0] != 0``.
    """

    def __init__(self, b: Sequence[float], a: Sequence[float]) -> None:
        b = np.atleast_1d(np.asarray(b, dtype=float))
        a = np.atleast_1d(np.asarray(a, dtype=float))
        if a[0] == 0.0:
            raise ModelParameterError('the leading denominator coefficient a[0] must be non-zero')
        n = max(b.size, a.size)
        b = np.pad(b, (0, n - b.size)) / a[0]
        a = np.pad(a, (0, n - a.size)) / a[0]
        self.b = tuple(float(v) for v in b)
        self.a = tuple(float(v) for v in a)
        self._z = [0.0] * (n - 1)

    def poles(self) -> np.ndarray:
        """Poles in the z-plane."""
        return np.roots(self.a) if len(self.a) > 1 else np.array([])

    def is_stable(self) -> bool:
        """True when every pole lies strictly inside the unit circle."""
        p = self.poles()
        return bool(p.size == 0 or np.max(np.abs(p)) < 1.0)

    def kernel_state(self) -> FilterKernelState:
        """The filter as its compiled step takes it (``filters_kernel.h``)."""
        return FilterKernelState(b=self.b, a=self.a, z=tuple(self._z))

    def reset(self) -> None:
        """Zero the state."""
        self._z = [0.0] * len(self._z)

    def step(self, x: float) -> float:
        """Filter one sample."""
        z = self._z
        b = self.b
        a = self.a
        y = b[0] * x + (z[0] if z else 0.0)
        n = len(z)
        for i in range(n - 1):
            z[i] = z[i + 1] + b[i + 1] * x - a[i + 1] * y
        if n:
            z[n - 1] = b[n] * x - a[n] * y
        return y
