"""A three-variable controller in the manner of MTS's TVC: feed-forward of the reference displacement, velocity and
acceleration with gains from the controller's linear model, plus feedback of the displacement and acceleration
errors.

    shake-table simulate --mode nde --controller examples/controllers/tvc.py
    shake-table simulate --mode nde --controller examples/controllers/tvc.py --controller-param kp=1.0

Written only against the contract (docs/controllers.md). The feed-forward inverts the model ``G0d(s) = N(s) / D(s)``
to second order at low frequency, ``1 / G0d(s) ~ q0 + q1 s + q2 s^2`` (the series of ``D / N`` at ``s = 0``; for
the bare table of Eq. 1 exactly ``1 + (c0 / k0) s + (m0 / k0) s^2``), and leads it by the model delay tau_bar::

    u[k + 1] = q0 d_r[j] + q1 v_r[j] + q2 a_r[j]                       (j = k + 1 + tau_bar / dt)
             + kp (d_r[k] - y0[k]) + ka q2 (a_r[k] - y0''[k])

with ``d_r, v_r, a_r`` the context's reference motion and ``y0, y0''`` the measured table displacement and
acceleration. Parameters (``--controller-param``): ``kp`` (displacement-error gain, default 3.0), ``ka``
(acceleration-error gain, as a fraction of the feed-forward's, default 0.0), ``kv_scale``, ``ka_scale`` (scales of
the feed-forward's velocity and acceleration gains, default 1.0). How the defaults were chosen: docs/controllers.md
"Two controllers from the literature".

After: MTS Systems, "Three-Variable Control" (TVC) of the 469D seismic controller, and Nakata (2010) on
three-variable control of shake tables; here without the TVC's delta-P (force) feedback, which a
displacement-controlled table of this project does not measure.
"""

from __future__ import annotations


class ThreeVariableController:
    """The law above on plain lists (the context's arrays as lists: a step costs a few list reads)."""

    def __init__(self, context) -> None:
        p = dict(context.params)
        self.kp = float(p.pop('kp', 3.0))
        self.ka = float(p.pop('ka', 0.0))
        kv_scale = float(p.pop('kv_scale', 1.0))
        ka_scale = float(p.pop('ka_scale', 1.0))
        if p:
            raise ValueError(f'unknown parameter(s) {sorted(p)}; this controller takes kp, ka, kv_scale, ka_scale')
        q0, q1, q2 = context.model.inverse_series(3)
        self.q0, self.q1, self.q2 = q0, q1 * kv_scale, q2 * ka_scale
        self.advance = int(round(context.model.delay_s / context.dt))
        self.d = context.reference_displacement.tolist()
        self.v = context.reference_velocity.tolist()
        self.a = context.reference_acceleration.tolist()
        self.last = len(self.d) - 1

    def feedforward(self, target: int) -> float:
        j = min(target + self.advance, self.last)
        return self.q0 * self.d[j] + self.q1 * self.v[j] + self.q2 * self.a[j]

    def update(self, step: int, state) -> dict:
        ff = self.feedforward(step + 1)
        k = min(step, self.last)
        fb = self.kp * (self.d[k] - state.displacement) + self.ka * self.q2 * (self.a[k] - state.acceleration)
        return {'command': ff + fb, 'feedforward': ff, 'feedback': fb, 'next_feedforward': self.feedforward(step + 2)}


def make_controller(context):
    """The contract's factory."""
    return ThreeVariableController(context)
