"""The table-controller contract: what a controller of the user's is given, and what it answers.

A controller is made once per run by a factory (the ``make_controller(context)`` of a file, a registered entry
point, or a built-in) and then answers every table state with the command of the next step::

    def make_controller(context):          # context: ControllerContext
        return MyController(context)

    class MyController:
        def update(self, step, state):     # state: TableStateView of `step`
            return command                 # [m], applied during step + 1; or a mapping (below)
        # optional: initial_command() -> float (step 0's command, default 0.0), reset(), close()

The answer is a float (the command) or a mapping with ``command`` and any of ``feedforward`` and ``feedback`` [m]
(a command without them counts as feed-forward: a late answer is stood in for by the last command, held) and
further named floats: the controller's own diagnostics, recorded in the bag and drawn by ``analyze``, named by
its first answer (``nonlinear_signal`` is NSBC's, which the plant's interlock guards; ``next_feedforward`` is the
stand-in for a late next answer, not a diagnostic). :class:`ContractController` turns any such controller into the
step interface the experiment loop, the offline simulation and the controller node drive (``update(step,
acceleration, displacement, command, disturbance) -> CommandParts``), checking every answer. docs/controllers.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike

from nsbc_controller.controller import CommandParts
from nsbc_controller.errors import ControllerLoadError, ControllerRuntimeError
from nsbc_controller.feedforward import integrated_reference

#: What the experiment's run is, as a controller sees it (the case's modes).
CONTEXT_MODES = ('nde', 'mounted', 'bare')
#: The answer fields the step interface keeps apart from the diagnostics.
ANSWER_PARTS = ('command', 'feedforward', 'feedback')


@dataclass(frozen=True)
class ControllerModel:
    """The controller's linear model of the controlled system: ``G0d(s) = y0(s) / u(s)`` (paper Eq. 13, the
    first-mode model of a structure file, or an identified one), continuous coefficients, highest power first,
    and the model delay tau_bar."""

    numerator: tuple[float, ...]
    denominator: tuple[float, ...]
    delay_s: float

    def inverse_series(self, terms: int = 3, delayed: bool = False) -> tuple[float, ...]:
        """The model's inverse at low frequency: the first ``terms`` coefficients ``q_i`` of ``1 / G0d(s) = D(s) /
        N(s) = q0 + q1 s + q2 s^2 + ...`` (with ``delayed``, of ``e^{s delay_s} D(s) / N(s)``), ascending powers.

        For the bare table of Eq. 1, ``G0d = k0 / (m0 s^2 + c0 s + k0)``, it is ``(1, c0 / k0, m0 / k0)`` exactly:
        the gains of a three-variable feed-forward (examples/controllers/tvc.py, ats.py).
        """
        n = [float(v) for v in reversed(self.numerator)] + [0.0] * terms
        d = [float(v) for v in reversed(self.denominator)] + [0.0] * terms
        if n[0] == 0.0:
            raise ControllerLoadError('the model has a zero at s = 0: it has no static gain to invert')
        q: list[float] = []
        for i in range(terms):             # the series division D / N, term by term
            q.append((d[i] - sum(q[j] * n[i - j] for j in range(i))) / n[0])
        if not delayed:
            return tuple(q)
        e = [1.0]                          # e^{s tau} = sum (tau s)^i / i!
        for i in range(1, terms):
            e.append(e[-1] * self.delay_s / i)
        return tuple(sum(e[j] * q[i - j] for j in range(i + 1)) for i in range(terms))


@dataclass(frozen=True)
class ControllerContext:
    """What a controller is made with, once per run (read-only: the arrays cannot be written)."""

    dt: float                                   # the control period [s]
    steps: int                                  # steps of the run's reference
    reference_acceleration: np.ndarray          # the experiment's reference, exactly as scored [m/s^2]
    reference_velocity: np.ndarray              # integrated as the feed-forward integrates it [m/s]
    reference_displacement: np.ndarray          # [m]
    model: ControllerModel
    mode: str                                   # 'nde', 'mounted' or 'bare'
    params: Mapping[str, object] = field(default_factory=lambda: MappingProxyType({}))


def make_context(reference: ArrayLike, dt: float, model: ControllerModel, mode: str,
                 params: Mapping[str, object] | None = None, highpass_hz: float | None = None) -> ControllerContext:
    """The context of a run of ``reference`` (its velocity and displacement integrated with the feed-forward's
    baseline high-pass, :func:`~nsbc_controller.feedforward.integrated_reference`)."""
    if mode not in CONTEXT_MODES:
        raise ControllerLoadError(f'mode must be one of {CONTEXT_MODES}, got {mode!r}')
    acc = np.array(reference, dtype=float)
    if acc.ndim != 1 or acc.size == 0:
        raise ControllerLoadError('the reference must be a non-empty 1-D array')
    kwargs = {} if highpass_hz is None else {'highpass_hz': highpass_hz}
    vel, disp = integrated_reference(acc, dt, **kwargs)
    for a in (acc, vel, disp):
        a.setflags(write=False)
    return ControllerContext(dt=float(dt), steps=int(acc.size), reference_acceleration=acc,
                             reference_velocity=vel, reference_displacement=disp, model=model, mode=mode,
                             params=MappingProxyType(dict(params or {})))


class TableStateView:
    """The table state of one step, as a controller sees it (SI units)."""

    __slots__ = ('step', 'displacement', 'acceleration', 'command', 'disturbance')

    def __init__(self, step: int, displacement: float, acceleration: float, command: float,
                 disturbance: float) -> None:
        self.step = step                    # [-]
        self.displacement = displacement    # measured table displacement [m]
        self.acceleration = acceleration    # measured table acceleration [m/s^2]
        self.command = command              # the command applied during this step [m]
        self.disturbance = disturbance      # the NDE u_d applied during this step, 0 outside NDE [m]

    def __repr__(self) -> str:
        return (f'TableStateView(step={self.step}, displacement={self.displacement!r}, acceleration='
                f'{self.acceleration!r}, command={self.command!r}, disturbance={self.disturbance!r})')


def _number(value: object, what: str, where: str) -> float:
    """``value`` as a finite float; ControllerRuntimeError naming ``what`` (a field, or the answer) otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ControllerRuntimeError(f'{where}: {what} is {type(value).__name__} {value!r}, not a number')
    v = float(value)
    if not math.isfinite(v):
        raise ControllerRuntimeError(f'{where}: {what} is {v}, not a finite number')
    return v


def parse_answer(answer: object, where: str | Callable[[], str]) -> tuple[float, float, float, dict[str, float]]:
    """``(command, feedforward, feedback, diagnostics)`` of one answer (a float or a mapping with ``command``; the
    feed-forward part defaults to what is not feedback); ControllerRuntimeError naming ``where`` (the controller
    and the step, or a callable that tells them: made only for the message) for anything else."""
    if type(answer) is float and answer - answer == 0.0:   # a finite float: the command alone
        return answer, answer, 0.0, {}
    try:
        return _parse(answer, where if isinstance(where, str) else '')
    except ControllerRuntimeError:
        if isinstance(where, str):
            raise
        return _parse(answer, where())                      # again, to say where


def _parse(answer: object, where: str) -> tuple[float, float, float, dict[str, float]]:
    if type(answer) is not dict and not isinstance(answer, Mapping):
        command = _number(answer, 'the answer', where)
        return command, command, 0.0, {}
    if 'command' not in answer:
        raise ControllerRuntimeError(f'{where}: the answer has no "command" (it has {sorted(map(str, answer))})')
    values = dict(answer)
    try:            # at 1 kHz: all finite floats (their sum is a finite float) pass as they are
        total = sum(values.values())
        fast = type(total) is float and total - total == 0.0 and bool not in map(type, values.values())
    except (TypeError, ValueError):
        fast = False
    if not fast:
        values = {k if type(k) is str else str(k): _number(v, f'"{k}"', where) for k, v in answer.items()}
    command = values.pop('command')
    feedback = values.pop('feedback', 0.0)
    # without a feed-forward part, what is not feedback is: a late answer is then stood in for by this command
    return command, values.pop('feedforward', command - feedback), feedback, values


class ContractController:
    """A controller of the contract behind the step interface of the experiment loop and the controller node.

    Parameters
    ----------
    controller : object
        What ``make_controller`` returned: it has ``update(step, state)``.
    context : ControllerContext
        The run's context.
    name : str
        The controller's name or file, for the messages.
    """

    def __init__(self, controller: object, context: ControllerContext, name: str) -> None:
        if not callable(getattr(controller, 'update', None)):
            raise ControllerLoadError(f'{name}: make_controller returned {type(controller).__name__}, which has no '
                                      'update(step, state) method')
        self.controller = controller
        self.context = context
        self.name = name
        self._update = controller.update
        #: the names of the diagnostics the controller reported (its first answer's), in order; None before it
        self.diagnostic_names: tuple[str, ...] | None = None
        #: no prepared command to check before the run: the interlocks guard every command it answers
        self.feedforward = np.zeros(0)

    @property
    def steps(self) -> int:
        """Steps of the run's reference."""
        return self.context.steps

    def initial_commands(self) -> list[float]:
        """Step 0's command: the controller's ``initial_command()``, else 0.0."""
        first = getattr(self.controller, 'initial_command', None)
        if first is None:
            return [0.0]
        try:
            value = first()
        except Exception as err:
            raise ControllerRuntimeError(f'{self.name}: initial_command() raised {type(err).__name__}: {err}') \
                from err
        return [_number(value, 'initial_command()', self.name)]

    def reset(self) -> None:
        """The controller's ``reset()``, if it has one."""
        reset = getattr(self.controller, 'reset', None)
        if reset is not None:
            reset()

    def close(self) -> None:
        """The controller's ``close()``, if it has one."""
        close = getattr(self.controller, 'close', None)
        if close is not None:
            close()

    def update(self, step: int, measured_acceleration: float, displacement: float = 0.0, command: float = 0.0,
               disturbance: float = 0.0) -> CommandParts:
        """Answer the state of ``step`` (the step interface): the controller's answer, checked."""
        state = TableStateView(step, displacement, measured_acceleration, command, disturbance)
        try:
            answer = self._update(step, state)
        except Exception as err:
            raise ControllerRuntimeError(f'{self.name} raised at step {step}: {type(err).__name__}: {err}') from err
        cmd, ff, fb, diagnostics = parse_answer(answer, lambda: f'{self.name} at step {step}')
        names = self.diagnostic_names
        if names is None:
            names = self.diagnostic_names = tuple(k for k in diagnostics if k != 'next_feedforward')
        if diagnostics:
            get = diagnostics.get
            # a name of the first answer missing later is NaN in the record; a name first seen later is not kept
            return CommandParts(cmd, ff, fb, get('model_acceleration', 0.0), get('nonlinear_signal', 0.0),
                                get('next_feedforward', ff), tuple(get(n, math.nan) for n in names))
        return CommandParts(cmd, ff, fb, 0.0, 0.0, ff, (math.nan,) * len(names))
