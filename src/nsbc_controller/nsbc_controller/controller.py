"""The NSBC / IBC controller core (paper Eq. 8, 14): ``u = K_r r'' + K_sigma sigma'' (+ K_e e'')``.

Timing protocol (the same offline and in the ROS graph): the plant publishes its state for step k at the end of
step k; the controller answers with the command the plant applies during step ``k + transport_steps`` (1: one
hop). Commands are indexed by the step at which they are applied, so the model delay is the table's own delay
``tau_bar`` (4 ms); measured from the step whose state the controller answers, the feed-forward is advanced by
``tau_bar + transport_steps * dt`` - the graph's transport delay is part of the total delay the model accounts for.

IBC is the same controller with K_sigma = 0 (and no K_e).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from nsbc_controller.errors import ModelParameterError
from nsbc_controller.feedback import error_feedback, nonlinear_signal_feedback
from nsbc_controller.feedforward import prepare_feedforward
from nsbc_controller.filters import DiscreteFilter, FilterKernelState
from nsbc_controller.linear_model import DiscreteAccelerationModel
from nsbc_controller.settings import CONTROLLERS, ControllerSettings


@dataclass
class CommandParts:
    """One answer of the controller.

    ``diagnostics`` are the controller's own signals of the step, in the order of its ``diagnostic_names``
    (``ControllerCommand.diagnostics`` on the wire); NSBC's two are also kept by name, for the interlock on the
    nonlinear signal and the offline simulation's time histories.
    """

    command: float                 # u for step k + transport_steps [m]
    feedforward: float             # K_r r'' part [m]
    feedback: float                # K_sigma sigma'' (+ K_e e'') part [m]
    model_acceleration: float = 0.0   # ybar0''[k] [m/s^2] (NSBC's; 0 for a controller that reports none)
    nonlinear_signal: float = 0.0     # sigma''[k] = y0''[k] - ybar0''[k] [m/s^2] (NSBC's; idem)
    next_feedforward: float = 0.0  # K_r r'' one step further, a stand-in when the next answer is late [m]
    diagnostics: tuple[float, ...] = ()


@dataclass(frozen=True)
class SignalBasedControllerKernelState:
    """A :class:`SignalBasedController` (one step of transport) as its compiled step takes it
    (``controller_kernel.h``)."""

    model: FilterKernelState                # G0a(z): the model acceleration
    k_sigma: FilterKernelState | None       # K_sigma (NSBC), None for IBC
    k_e: FilterKernelState | None           # K_e (error feedback), None without
    applied: tuple[float, ...]              # commands in flight, oldest (u[k - nd]) first [m]
    feedforward: tuple[float, ...]          # K_r r'' per step [m]
    reference: tuple[float, ...]            # r'' per step [m/s^2]


class SignalBasedController:
    """NSBC (or IBC) for one prepared reference.

    Parameters
    ----------
    reference : array_like
        Reference acceleration r'' per step [m/s^2].
    model : DiscreteAccelerationModel
        The controller's linear model G0a(z).
    settings : ControllerSettings
        Kind, delays, bands.
    """

    #: the signals of :attr:`CommandParts.diagnostics`, in order (the run's ``ControllerSignals``)
    diagnostic_names = ('model_acceleration', 'nonlinear_signal')

    def __init__(self, reference: ArrayLike, model: DiscreteAccelerationModel,
                 settings: ControllerSettings = ControllerSettings()) -> None:
        settings.validate(model.dt)
        if settings.kind not in CONTROLLERS:
            raise ModelParameterError(f'the signal-based controller is ibc or nsbc, got {settings.kind!r} (other '
                                      'controllers come through nsbc_controller.registry)')
        self.settings = settings
        self.model = model
        self.reference = np.asarray(reference, dtype=float)
        nd = int(round(settings.model_delay / model.dt))
        self.model_delay_steps = nd
        self.feedforward = prepare_feedforward(self.reference, model, nd, settings.highpass_hz)
        self._ff = self.feedforward.tolist()
        self._ref = self.reference.tolist()
        self._model = DiscreteFilter(model.b, model.a)
        self._k_sigma = (nonlinear_signal_feedback(model, settings.feedback_band_hz, settings.feedback_gain)
                         if settings.kind == 'nsbc' else None)
        self._k_e = (error_feedback(model, settings.error_gain, settings.feedback_band_hz)
                     if settings.error_gain > 0.0 else None)
        self.reset()

    @property
    def steps(self) -> int:
        """Number of steps of the reference."""
        return len(self._ref)

    def reset(self) -> None:
        """Back to the state before the run: every applied command so far is 0."""
        self._model.reset()
        if self._k_sigma is not None:
            self._k_sigma.reset()
        if self._k_e is not None:
            self._k_e.reset()
        # Commands applied at steps k - nd .. k + transport - 1, oldest first (all 0 before the run).
        self._applied: deque[float] = deque([0.0] * (self.model_delay_steps + self.settings.transport_steps))

    def initial_commands(self) -> list[float]:
        """Commands for steps 0 .. transport_steps - 1, applied before any state has been answered (zeros)."""
        return [0.0] * self.settings.transport_steps

    def kernel_state(self) -> SignalBasedControllerKernelState | None:
        """The filters, the commands in flight and the prepared signals as the compiled step takes them
        (``controller_kernel.h``), or None for a transport other than one step."""
        if self.settings.transport_steps != 1:
            return None
        return SignalBasedControllerKernelState(
            model=self._model.kernel_state(),
            k_sigma=self._k_sigma.kernel_state() if self._k_sigma is not None else None,
            k_e=self._k_e.kernel_state() if self._k_e is not None else None,
            applied=tuple(self._applied), feedforward=tuple(self._ff), reference=tuple(self._ref))

    def update(self, step: int, measured_acceleration: float, displacement: float = 0.0, command: float = 0.0,
               disturbance: float = 0.0) -> CommandParts:
        """Answer the state of ``step``: return the command for ``step + transport_steps``.

        Must be called for every step in order (0, 1, 2, ...). The step interface of every controller (the
        contract's too, :class:`~nsbc_controller.contract.ContractController`): NSBC needs only the measured
        acceleration of the state.
        """
        applied = self._applied
        model_acc = self._model.step(applied.popleft())       # ybar0''[k], input u[k - nd]
        sigma = measured_acceleration - model_acc
        ref = self._ref[step] if step < len(self._ref) else 0.0
        feedback = self._k_sigma.step(sigma) if self._k_sigma is not None else 0.0
        if self._k_e is not None:
            feedback += self._k_e.step(ref - measured_acceleration)
        target = step + self.settings.transport_steps
        ff_list = self._ff
        ff = ff_list[target] if target < len(ff_list) else 0.0
        ff_next = ff_list[target + 1] if target + 1 < len(ff_list) else 0.0
        command = ff + feedback
        applied.append(command)
        return CommandParts(command=command, feedforward=ff, feedback=feedback, model_acceleration=model_acc,
                            nonlinear_signal=sigma, next_feedforward=ff_next, diagnostics=(model_acc, sigma))


class PlaybackController:
    """Plays a prepared command open loop (identification runs), with the controller's interface and timing.

    Parameters
    ----------
    commands : array_like
        Command applied at each step [m]; step 0 is applied before any answer (the plant starts from 0).
    """

    diagnostic_names = ()

    def __init__(self, commands: ArrayLike) -> None:
        self._u = np.asarray(commands, dtype=float).tolist()
        self.feedforward = np.asarray(self._u)

    @property
    def steps(self) -> int:
        """Number of steps."""
        return len(self._u)

    def initial_commands(self) -> list[float]:
        """The command of step 0 (applied before any state is answered)."""
        return [self._u[0] if self._u else 0.0]

    def update(self, step: int, measured_acceleration: float, displacement: float = 0.0, command: float = 0.0,
               disturbance: float = 0.0) -> CommandParts:
        """Answer the state of ``step`` with the command of ``step + 1`` (the step interface)."""
        u = self._u
        n = len(u)
        cmd = u[step + 1] if step + 1 < n else 0.0
        nxt = u[step + 2] if step + 2 < n else 0.0
        return CommandParts(command=cmd, feedforward=cmd, feedback=0.0, next_feedforward=nxt)
