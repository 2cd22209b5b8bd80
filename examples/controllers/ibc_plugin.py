"""IBC (the inverse-model feed-forward alone, paper Eq. 15) as a controller of the contract, from the project's
public cores.

    shake-table simulate --controller examples/controllers/ibc_plugin.py

Gives the built-in ``--controller ibc``'s numbers to the last bit. Its one parameter (``--controller-param``):
``highpass_hz``, the feed-forward's baseline high-pass. docs/controllers.md.
"""

from __future__ import annotations

from nsbc_controller.controller import SignalBasedController
from nsbc_controller.linear_model import DiscreteAccelerationModel
from nsbc_controller.settings import ControllerSettings


class InverseModelPlugin:
    """The feed-forward ``K_r r''`` prepared from the whole reference, played step by step."""

    def __init__(self, context) -> None:
        p = dict(context.params)
        highpass = float(p.pop('highpass_hz', ControllerSettings().highpass_hz))
        if p:
            raise ValueError(f'unknown parameter(s) {sorted(p)}')
        settings = ControllerSettings(kind='ibc', model_delay=context.model.delay_s, highpass_hz=highpass)
        model = DiscreteAccelerationModel(context.model.numerator, context.model.denominator, context.dt)
        self._core = SignalBasedController(context.reference_acceleration, model, settings)

    def update(self, step: int, state) -> dict:
        parts = self._core.update(step, state.acceleration)
        # sigma'' and the model acceleration as diagnostics, as the built-in reports them (the interlock on
        # sigma'' guards IBC too)
        return {'command': parts.command, 'feedforward': parts.feedforward, 'feedback': 0.0,
                'nonlinear_signal': parts.nonlinear_signal, 'model_acceleration': parts.model_acceleration,
                'next_feedforward': parts.next_feedforward}


def make_controller(context):
    """The contract's factory: IBC for this run."""
    return InverseModelPlugin(context)
