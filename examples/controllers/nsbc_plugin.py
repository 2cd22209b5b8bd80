"""NSBC (paper Eq. 14) as a controller of the contract, from the project's public cores.

    shake-table simulate --controller examples/controllers/nsbc_plugin.py

Gives the built-in ``--controller nsbc``'s numbers to the last bit: the same linear model (the context's G0d(s),
discretised as the built-in does), the same feed-forward of the context's reference, the same K_sigma. Its
parameters (``--controller-param NAME=VALUE``) are the built-in's settings: ``error_gain``, ``feedback_gain``,
``highpass_hz``, ``feedback_low_hz``, ``feedback_high_hz``. docs/controllers.md.
"""

from __future__ import annotations

from nsbc_controller.controller import SignalBasedController
from nsbc_controller.linear_model import DiscreteAccelerationModel
from nsbc_controller.settings import ControllerSettings

KIND = 'nsbc'


class SignalBasedPlugin:
    """The signal-based controller behind the contract: ``update(step, state)`` answers with the command and
    NSBC's signals as diagnostics."""

    def __init__(self, context, kind: str) -> None:
        p = dict(context.params)
        defaults = ControllerSettings()
        band = (float(p.pop('feedback_low_hz', defaults.feedback_band_hz[0])),
                float(p.pop('feedback_high_hz', defaults.feedback_band_hz[1])))
        settings = ControllerSettings(kind=kind, model_delay=context.model.delay_s, feedback_band_hz=band,
                                      error_gain=float(p.pop('error_gain', defaults.error_gain)),
                                      highpass_hz=float(p.pop('highpass_hz', defaults.highpass_hz)),
                                      feedback_gain=float(p.pop('feedback_gain', defaults.feedback_gain)))
        if p:
            raise ValueError(f'unknown parameter(s) {sorted(p)}')
        model = DiscreteAccelerationModel(context.model.numerator, context.model.denominator, context.dt)
        self._core = SignalBasedController(context.reference_acceleration, model, settings)

    def update(self, step: int, state) -> dict:
        parts = self._core.update(step, state.acceleration)
        return {'command': parts.command, 'feedforward': parts.feedforward, 'feedback': parts.feedback,
                'nonlinear_signal': parts.nonlinear_signal, 'model_acceleration': parts.model_acceleration,
                'next_feedforward': parts.next_feedforward}


def make_controller(context):
    """The contract's factory: NSBC for this run."""
    return SignalBasedPlugin(context, KIND)
