"""The controller's settings and its control laws by name (importable without numpy or scipy: the command line's
--help quotes their defaults and ranges)."""

from __future__ import annotations

from dataclasses import dataclass

from ground_motion.defaults import BASELINE_HZ
from nsbc_controller.errors import ModelParameterError
from shake_table_graph.schema import described, param
from shake_table_paper.values import FEEDBACK_BAND_HZ, TABLE_DELAY

#: The built-in control laws: ``ibc``, the inverse-model feed-forward alone; ``nsbc``, plus the nonlinear-signal
#: feedback (paper Eq. 7-10). Any other controller comes through ``nsbc_controller.registry``.
CONTROLLERS = ('ibc', 'nsbc')
#: Corner of the feed-forward's baseline high-pass [Hz] (``nsbc_controller.feedforward``): the record's baseline.
DEFAULT_HIGHPASS_HZ = BASELINE_HZ


@dataclass(frozen=True)
class ControllerSettings:
    """Design choices of the controller (defaults: the paper's)."""

    kind: str = param('nsbc', 'control law: ibc or nsbc (built in), the name of an installed controller, or a '
                      '.py file defining make_controller(context) (docs/controllers.md)', name='controller')
    model_delay: float = param(TABLE_DELAY, 'model delay tau_bar of the table', 's', 0.0, 1.0)
    transport_steps: int = 1                                      # steps from a state to its command
    feedback_band_hz: tuple[float, float] = FEEDBACK_BAND_HZ    # F_sigma's corners (two ROS parameters)
    error_gain: float = param(0.0, 'gain of the error feedback K_e (0 = off)', '-', 0.0, 100.0)
    highpass_hz: float = param(DEFAULT_HIGHPASS_HZ, 'feed-forward baseline high-pass', 'Hz', 1e-4, 0.99)
    feedback_gain: float = param(1.0, 'scale of K_sigma (1 = the paper; < 0 inverts the feedback, for tests of '
                                 'the instability interlock)', '-', -10.0, 10.0)

    def validate(self, dt: float) -> None:
        """Raise ModelParameterError for a setting outside its range."""
        if not isinstance(self.kind, str) or not self.kind:
            raise ModelParameterError(f'controller must be a name or a .py file, got {self.kind!r}')
        if self.model_delay < 0.0 or abs(round(self.model_delay / dt) * dt - self.model_delay) > 1e-9:
            raise ModelParameterError(f'model delay must be a whole number >= 0 of {dt} s steps, '
                                      f'got {self.model_delay}')
        if self.transport_steps < 1:
            raise ModelParameterError(f'transport_steps must be >= 1, got {self.transport_steps}')
        if self.error_gain < 0.0:
            raise ModelParameterError(f'error_gain must be >= 0, got {self.error_gain}')
        _, gain = described(ControllerSettings, 'feedback_gain')
        if not gain.low <= self.feedback_gain <= gain.high:
            raise ModelParameterError(f'feedback_gain must be in [{gain.low:g}, {gain.high:g}], got '
                                      f'{self.feedback_gain}')
