"""A displacement-tracking table controller: the reference displacement fed forward ahead of the table's delay,
plus a proportional correction of the displacement error.

    shake-table simulate --mode nde --controller examples/controllers/displacement_tracking.py \
        --controller-param gain=0.2

The table of this project is displacement-controlled (paper Eq. 1: ``G0d = k0 / (m0 s^2 + c0 s + k0)``), so its
displacement follows a command at low frequency; this law is the simplest one that uses that:

    u[k + 1] = d_r[k + 1 + n_d] + K_p (d_r[k] - y0[k]),     n_d = tau_bar / dt

with ``d_r`` the context's reference displacement, ``n_d`` the model delay in steps and ``K_p`` the parameter
``gain`` (default 0.2). It is written against the contract in plain Python, and ``external_node.py`` beside it runs
the same law (:class:`DisplacementTracking`) in a ROS node of its own, which is how the two are checked against
each other (they give the same numbers).
"""

from __future__ import annotations


class DisplacementTracking:
    """The law, on plain lists: ``update(step, displacement) -> (feed-forward, feedback)`` of the command of
    ``step + 1``, and :meth:`feedforward` of any step (the stand-in of a late answer)."""

    def __init__(self, displacement: list[float], advance_steps: int, gain: float) -> None:
        if not displacement:
            raise ValueError('the reference displacement is empty')
        if advance_steps < 0:
            raise ValueError(f'the advance must be >= 0 steps, got {advance_steps}')
        self.d = list(displacement)
        self.advance = advance_steps
        self.gain = gain

    def feedforward(self, target: int) -> float:
        """The feed-forward of the command applied during step ``target``."""
        return self.d[min(target + self.advance, len(self.d) - 1)]

    def update(self, step: int, displacement: float) -> tuple[float, float]:
        ff = self.feedforward(step + 1)
        error = (self.d[step] if step < len(self.d) else 0.0) - displacement
        return ff, self.gain * error


class _Contract:
    def __init__(self, law: DisplacementTracking) -> None:
        self.law = law

    def update(self, step: int, state) -> dict:
        ff, fb = self.law.update(step, state.displacement)
        return {'command': ff + fb, 'feedforward': ff, 'feedback': fb,
                'next_feedforward': self.law.feedforward(step + 2)}


def make_controller(context):
    """The contract's factory: ``gain`` (K_p, default 0.2) from ``context.params``."""
    params = dict(context.params)
    gain = float(params.pop('gain', 0.2))
    if params:
        raise ValueError(f'unknown parameter(s) {sorted(params)}; this controller takes gain')
    advance = int(round(context.model.delay_s / context.dt))
    return _Contract(DisplacementTracking(context.reference_displacement.tolist(), advance, gain))
