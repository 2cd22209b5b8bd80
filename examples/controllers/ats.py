"""An adaptive delay and amplitude compensator in the manner of the adaptive time series (ATS) compensator of Chae,
Kazemibidokhti and Ricles (2013): the command is a combination of the reference displacement and its derivatives,
whose coefficients are fitted online, by least squares over a moving window, to how the table actually answers.

    shake-table simulate --mode nde --controller examples/controllers/ats.py

Written only against the contract (docs/controllers.md)::

    u[k + 1] = a0 d_r[k + 1] + a1 v_r[k + 1] + a2 a_r[k + 1]

with ``d_r, v_r, a_r`` the context's reference motion. The coefficients start from the controller's model - the
low-frequency inverse of ``G0d(s)`` with its delay, ``e^{s tau_bar} D(s) / N(s) ~ a0 + a1 s + a2 s^2`` - and every
``every`` steps are fitted to the last ``window`` steps of what the table did: the commands it was given, ``u``,
against its measured displacement and the displacement's first and second derivatives,

    min over (a0, a1, a2) of  sum_i (u_i - a0 y_i - a1 y'_i - a2 y''_i)^2

(Chae et al.'s Eq. 9-11; a new fit is reached linearly over the next ``every`` steps, so the command has no
step), the derivatives by central differences of the displacement after the same low-pass on
both sides (``lowpass_hz``: the relation is linear, so filtering both sides alike keeps it and keeps the sensor
noise out). A fit is taken only where the window moved the table (``min_motion``, m RMS), and each coefficient
stays within its bounds (``a0`` within [0.5, 2] of the model's, ``a1``, ``a2`` within [0, 4] of theirs): the
adaptation cannot run away. Parameters (``--controller-param``): ``window`` (4000 steps), ``every`` (200),
``lowpass_hz`` (10.0), ``min_motion`` (0.002), ``adapt`` (true). How the defaults were chosen: docs/controllers.md
"Two controllers from the literature".

After: C. Chae, K. Kazemibidokhti and J. M. Ricles, "Adaptive time series compensator for delay compensation of
servo-hydraulic actuator systems for real-time hybrid simulation", Earthquake Engineering & Structural Dynamics
42 (2013) 1697-1715.
"""

from __future__ import annotations

import math

import numpy as np


class AdaptiveTimeSeries:
    """The compensator: the reference as lists, the table's recent answer in a window, the coefficients."""

    def __init__(self, context) -> None:
        p = dict(context.params)
        self.window = int(p.pop('window', 4000))
        self.every = int(p.pop('every', 200))
        lowpass_hz = float(p.pop('lowpass_hz', 10.0))
        self.min_motion = float(p.pop('min_motion', 0.002))
        self.adapt = bool(p.pop('adapt', True))
        if p:
            raise ValueError(f'unknown parameter(s) {sorted(p)}; this controller takes window, every, lowpass_hz, '
                             'min_motion, adapt')
        if self.window < 10 or self.every < 1:
            raise ValueError(f'window must be >= 10 and every >= 1 steps, got {self.window} and {self.every}')
        self.dt = context.dt
        self.initial = context.model.inverse_series(3, delayed=True)
        a0, a1, a2 = self.initial
        self.bounds = ((0.5 * a0, 2.0 * a0), (0.0, 4.0 * max(a1, 0.0)), (0.0, 4.0 * max(a2, 0.0)))
        self.a = list(self.initial)           # the coefficients in use
        self._from = list(self.initial)       # a new fit is reached linearly over the next `every` steps: a step
        self._to = list(self.initial)         # change of a coefficient would be a step of the command
        self._since = self.every
        self.d = context.reference_displacement.tolist()
        self.v = context.reference_velocity.tolist()
        self.r = context.reference_acceleration.tolist()
        self.last = len(self.d) - 1
        # the same first-order low-pass on the commands and on the displacements
        self.alpha = math.exp(-2.0 * math.pi * lowpass_hz * self.dt)
        self.u_f = 0.0
        self.y_f = 0.0
        self.u_hist: list[float] = []
        self.y_hist: list[float] = []
        self.fits = 0

    def feedforward(self, target: int) -> float:
        j = min(target, self.last)
        a0, a1, a2 = self.a
        return a0 * self.d[j] + a1 * self.v[j] + a2 * self.r[j]

    def _fit(self) -> None:
        u = np.asarray(self.u_hist[-self.window:])
        y = np.asarray(self.y_hist[-self.window:])
        if y.size < self.window or float(np.sqrt(np.mean((y - y.mean()) ** 2))) < self.min_motion:
            return                          # the table did not move enough to tell the coefficients
        dt = self.dt
        yv = (y[2:] - y[:-2]) / (2.0 * dt)
        ya = (y[2:] - 2.0 * y[1:-1] + y[:-2]) / dt ** 2
        x = np.column_stack([y[1:-1], yv, ya])
        coef, *_ = np.linalg.lstsq(x, u[1:-1], rcond=None)
        if not np.all(np.isfinite(coef)):
            return
        self._from = list(self.a)
        self._to = [min(max(float(c), lo), hi) for c, (lo, hi) in zip(coef, self.bounds)]
        self._since = 0
        self.fits += 1

    def update(self, step: int, state) -> dict:
        al = self.alpha
        self.u_f = al * self.u_f + (1.0 - al) * state.command         # what was applied during this step
        self.y_f = al * self.y_f + (1.0 - al) * state.displacement    # and what the table did
        self.u_hist.append(self.u_f)
        self.y_hist.append(self.y_f)
        if len(self.u_hist) > 2 * self.window:
            del self.u_hist[:self.window]
            del self.y_hist[:self.window]
        if self.adapt and step > 0 and step % self.every == 0:
            self._fit()
        if self._since < self.every:
            self._since += 1
            w = self._since / self.every
            self.a = [f + (t - f) * w for f, t in zip(self._from, self._to)]
        ff = self.feedforward(step + 1)
        a0, a1, a2 = self.a
        return {'command': ff, 'feedforward': ff, 'feedback': 0.0, 'next_feedforward': self.feedforward(step + 2),
                'a0': a0, 'a1': a1, 'a2': a2}


def make_controller(context):
    """The contract's factory."""
    return AdaptiveTimeSeries(context)
