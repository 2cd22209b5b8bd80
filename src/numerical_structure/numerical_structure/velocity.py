"""Table velocity from measured displacement and acceleration (paper Eq. 6, data fusion after Stoten 2001).

    v(s) = F_d(s) y(s) + F_a(s) a(s),   F_a = 1 / (s + wc),   F_d = s wc / (s + wc)

Below ``wc`` the estimate follows the differentiated displacement, above it the integrated acceleration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numerical_structure.errors import StructureParameterError
from shake_table_paper.values import VELOCITY_SWITCHING_HZ


@dataclass(frozen=True)
class VelocityFusionKernelState:
    """A :class:`VelocityFusion` as its compiled step takes it (``velocity_kernel.h``)."""

    alpha: float      # exp(-wc dt)
    gain_d: float     # (1 - alpha) / dt
    gain_a: float     # (1 - alpha) / wc
    v: float          # the estimate [m/s]
    y_prev: float     # the displacement of the step before [m]


class VelocityFusion:
    """Discrete Eq. 6, exact for the signals of a 1 ms sampled table.

    Written as ``v = (wc * y' + a) / (s + wc)`` and discretised with a zero-order hold of its input over each
    step: the acceleration of a step is its average over the step (the sensor convention of ``table_plant``)
    and ``y'`` over a step is the displacement increment divided by ``dt``::

        v[k] = alpha v[k-1] + (1 - alpha) (y[k] - y[k-1]) / dt + (1 - alpha) / wc * a[k],  alpha = exp(-wc dt)

    so a constant velocity and a constant acceleration are both tracked without bias.

    Parameters
    ----------
    dt : float
        Sampling interval [s].
    switching_hz : float
        Switching frequency ``wc / 2 pi`` [Hz], inside (0, Nyquist).
    """

    def __init__(self, dt: float, switching_hz: float = VELOCITY_SWITCHING_HZ) -> None:
        if not dt > 0.0:
            raise StructureParameterError(f'dt must be > 0 s, got {dt}')
        if not 0.0 < switching_hz < 0.5 / dt:
            raise StructureParameterError(
                f'switching frequency must be in (0, {0.5 / dt:g}) Hz, got {switching_hz}')
        wc = 2.0 * math.pi * switching_hz
        self.dt = dt
        self._alpha = math.exp(-wc * dt)
        self._gain_d = (1.0 - self._alpha) / dt
        self._gain_a = (1.0 - self._alpha) / wc
        self._v = 0.0
        self._y_prev = 0.0

    def reset(self, displacement: float = 0.0, velocity: float = 0.0) -> None:
        """Restart from a known displacement and velocity."""
        self._v = velocity
        self._y_prev = displacement

    def kernel_state(self) -> VelocityFusionKernelState:
        """The fusion as its compiled step takes it (``velocity_kernel.h``)."""
        return VelocityFusionKernelState(alpha=self._alpha, gain_d=self._gain_d, gain_a=self._gain_a, v=self._v,
                                         y_prev=self._y_prev)

    def update(self, displacement: float, acceleration: float) -> float:
        """Take the samples of one step; return the velocity estimate at the end of the step [m/s]."""
        self._v = (self._alpha * self._v + self._gain_d * (displacement - self._y_prev)
                   + self._gain_a * acceleration)
        self._y_prev = displacement
        return self._v
