"""The table's software interlocks: limits with actions, the answer watchdog, instability detection, the ramp.

Modelled on commercial table controllers (MTS 469-class): every limit has an action - ``indicate`` (count and
report) or ``abort`` (the interlock: drive is taken from the controller and the table ramps to neutral). The plant
node owns the only drive of the table, so it is where every check runs:

* before a step, on what is about to be applied: the command, its rate, the NDE disturbance, and the
  controller's nonlinear signal sigma'' and feedback part ``K_sigma sigma''`` (instability);
* after a step, on what the table did: displacement, velocity (Eq. 6 fusion of the measured displacement and
  acceleration, as on a real table) and acceleration.

A value that is not finite always aborts, whatever the limit's action: it cannot be applied or compared.

Defaults (``DEFAULT_LIMITS``) come from the paper's cases simulated offline (JMA Kobe NS 0-40 s, 50-100 %, linear
and nonlinear, IBC and NSBC, mounted and NDE; ``docs/reliability.md``): the largest values seen were 0.204 m,
1.01 m/s, 9.2 m/s^2, command 0.213 m and 1.18 m/s, disturbance 0.027 m, feedback 24 mm and sigma'' 3.8 m/s^2.
Each default bound sits at about twice that, the displacement and command ones under the 0.3 m stroke.

Instability (NSBC with a wrong model or gain) shows first in the feedback and in sigma''; a wrong-sign feedback
gain crossed the 50 mm feedback bound 2.2-5.5 s before the table reached 0.28 m in those simulations. A
growth-rate detector (:class:`GrowthDetector`) is available but off by default: the strong-motion onset of the
Kobe record grows the feedback as fast as an instability does, so a growth rate alone cannot tell them apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from numerical_structure.velocity import VelocityFusion, VelocityFusionKernelState
from shake_table_graph.schema import param
from table_plant.errors import TableParameterError

ACTIONS = ('indicate', 'abort')


@dataclass(frozen=True)
class Limit:
    """One limit: ``|value| <= bound`` or ``action``.

    Attributes
    ----------
    name : str
        Signal name (``displacement``, ``velocity``, ...).
    bound : float
        Largest allowed absolute value, > 0, in ``unit``.
    unit : str
        Unit of the signal.
    action : str
        ``indicate`` or ``abort``.
    """

    name: str
    bound: float
    unit: str
    action: str = 'abort'

    def validate(self) -> None:
        """Raise TableParameterError for a bound <= 0 or an unknown action."""
        if not (self.bound > 0.0 and math.isfinite(self.bound)):
            raise TableParameterError(f'limit_{self.name} must be a finite bound > 0 {self.unit}, got {self.bound}')
        if self.action not in ACTIONS:
            raise TableParameterError(f'limit_{self.name}_action must be one of {ACTIONS}, got {self.action!r}')


#: Checked before the step, on what is about to be applied.
INPUT_SIGNALS = ('command', 'command_rate', 'disturbance', 'feedback', 'nonlinear_signal')
#: Checked after the step, on what the table did.
OUTPUT_SIGNALS = ('displacement', 'velocity', 'acceleration')
#: A limit on a controller's own diagnostic is named ``diagnostic.NAME`` (NAME as the controller names it in its
#: answers: ``ControllerSignals``); checked before the step, on the answer about to be applied.
DIAGNOSTIC_PREFIX = 'diagnostic.'


def diagnostic_limit(name: str, bound: float, action: str = 'abort') -> Limit:
    """The limit ``diagnostic.NAME`` on a controller's diagnostic ``name`` (its units are the controller's)."""
    return Limit(DIAGNOSTIC_PREFIX + name, bound, '', action)


def parse_diagnostic_limit(text: str) -> Limit:
    """``'NAME=BOUND[:ACTION]'`` (the plant's ``diagnostic_limits``) as the limit ``diagnostic.NAME``.

    Raises
    ------
    TableParameterError
        Not of that form, NAME not an identifier, BOUND not a number > 0, or ACTION not one of ACTIONS.
    """
    name, sep, rest = text.partition('=')
    bound_text, _, action = rest.partition(':')
    if not sep or not name.isidentifier():
        raise TableParameterError(f'diagnostic limit {text!r}: expected NAME=BOUND[:ACTION], NAME a diagnostic of '
                                  'the controller')
    try:
        bound = float(bound_text)
    except ValueError:
        raise TableParameterError(f'diagnostic limit {text!r}: BOUND must be a number') from None
    limit = diagnostic_limit(name, bound, action or 'abort')
    limit.validate()
    return limit


def diagnostic_limit_text(limit: Limit) -> str:
    """The plant's ``diagnostic_limits`` item of ``limit`` (the inverse of :func:`parse_diagnostic_limit`)."""
    return f'{limit.name[len(DIAGNOSTIC_PREFIX):]}={limit.bound!r}:{limit.action}'


def is_diagnostic(limit_name: str) -> bool:
    """Whether ``limit_name`` is that of a limit on a controller's diagnostic (``diagnostic.NAME``)."""
    return limit_name.startswith(DIAGNOSTIC_PREFIX)

DEFAULT_LIMITS: dict[str, Limit] = {limit.name: limit for limit in (
    Limit('displacement', 0.28, 'm'),
    Limit('velocity', 2.0, 'm/s'),
    Limit('acceleration', 20.0, 'm/s^2'),
    Limit('command', 0.28, 'm'),
    Limit('command_rate', 2.5, 'm/s'),
    Limit('disturbance', 0.1, 'm'),
    Limit('feedback', 0.05, 'm'),
    Limit('nonlinear_signal', 8.0, 'm/s^2'),
)}


@dataclass(frozen=True)
class Trip:
    """A limit that was exceeded at ``step``."""

    limit: str
    value: float
    bound: float
    unit: str
    step: int

    @property
    def reason(self) -> str:
        """One line for the status and the log: limit, value, bound and step."""
        if not math.isfinite(self.value):
            return f'{self.limit} is {self.value} (not finite) at step {self.step}'
        unit = f' {self.unit}' if self.unit else ''      # a diagnostic's units are its controller's
        return f'{self.limit} limit: |{self.value:+.4g}|{unit} > {self.bound:g}{unit} at step {self.step}'



@dataclass
class Indication:
    """What an ``indicate`` limit saw over a run."""

    count: int = 0
    first_step: int = -1
    peak: float = 0.0


@dataclass(frozen=True)
class SafetySettings:
    """Limits, watchdog and the abort ramp of one run."""

    limits: dict[str, Limit] = field(default_factory=lambda: dict(DEFAULT_LIMITS))
    ramp_time: float = param(1.0, 'ramp of the table input to neutral after an abort', 's', 1e-3, 60.0,
                             name='abort_ramp_time')
    watchdog_steps: int = param(10, 'wall clock: consecutive late answers of one peer held before the watchdog '
                                'aborts', 'steps', 1, 100000)
    growth_window: float = param(0.5, 'window of the feedback growth detector', 's', 1e-3, 60.0)
    growth_factor: float = param(0.0, 'feedback peak growth per window that counts (0 = detector off)', '-', 0.0,
                                 1e3)
    growth_windows: int = param(4, 'consecutive growing windows that abort', '-', 1, 1000)
    growth_floor: float = param(0.01, 'feedback peak below which growth is ignored', 'm', 0.0, 10.0)

    def ramp_steps(self, dt: float) -> int:
        """Steps of the ramp to neutral after an abort (at least one)."""
        return max(1, round(self.ramp_time / dt))

    def validate(self, dt: float) -> None:
        """Raise TableParameterError naming the setting and its range."""
        for limit in self.limits.values():
            limit.validate()
        unknown = {n for n in self.limits if n not in DEFAULT_LIMITS
                   and not (is_diagnostic(n) and n[len(DIAGNOSTIC_PREFIX):].isidentifier())}
        if unknown:
            raise TableParameterError(f'unknown limits {sorted(unknown)}; known: {sorted(DEFAULT_LIMITS)}, and '
                                      f'{DIAGNOSTIC_PREFIX}NAME on a diagnostic NAME of the controller')
        if not self.ramp_time >= dt:
            raise TableParameterError(f'abort_ramp_time must be >= one step ({dt} s), got {self.ramp_time}')
        if self.watchdog_steps < 1:
            raise TableParameterError(f'watchdog_steps must be >= 1, got {self.watchdog_steps}')
        if self.growth_factor and not self.growth_factor > 1.0:
            raise TableParameterError(f'growth_factor must be 0 (off) or > 1, got {self.growth_factor}')
        if not self.growth_window >= dt:
            raise TableParameterError(f'growth_window must be >= one step ({dt} s), got {self.growth_window}')

    def with_limit(self, name: str, bound: float | None = None, action: str | None = None) -> SafetySettings:
        """A copy with one limit changed (or, for ``diagnostic.NAME``, added: ``bound`` is then required)."""
        if is_diagnostic(name) and name not in self.limits:
            if bound is None:
                raise TableParameterError(f'limit {name}: a limit on a diagnostic needs its bound')
            return replace(self, limits={**self.limits, name: Limit(name, bound, '', action or 'abort')})
        old = self.limits[name]
        limits = dict(self.limits)
        limits[name] = replace(old, bound=old.bound if bound is None else bound,
                               action=old.action if action is None else action)
        return replace(self, limits=limits)


class GrowthDetector:
    """Sustained growth of a signal's peak: ``windows`` consecutive windows each ``factor`` times the previous,
    the last above ``floor``.

    Parameters
    ----------
    window_steps : int
        Steps per window.
    factor : float
        Growth per window that counts (> 1).
    windows : int
        Consecutive growing windows that trip.
    floor : float
        Peak below which nothing trips (noise).
    """

    def __init__(self, window_steps: int, factor: float, windows: int, floor: float) -> None:
        self.window_steps = window_steps
        self.factor = factor
        self.windows = windows
        self.floor = floor
        self._n = 0
        self._peak = 0.0
        self._previous: float | None = None
        self.streak = 0

    def update(self, value: float) -> float | None:
        """Take one sample; return the window peak when it completes a trip, else None."""
        a = abs(value)
        if a > self._peak:
            self._peak = a
        self._n += 1
        if self._n < self.window_steps:
            return None
        peak, self._peak, self._n = self._peak, 0.0, 0
        prev, self._previous = self._previous, peak
        if prev is not None and peak > self.factor * prev:
            self.streak += 1
        else:
            self.streak = 0
        return peak if self.streak >= self.windows and peak > self.floor else None


@dataclass(frozen=True)
class MonitorKernelState:
    """A :class:`SafetyMonitor`'s fast path as its compiled form takes it (``safety_kernel.h``): the bound of each
    signal of INPUT_SIGNALS and OUTPUT_SIGNALS (inf: no limit) and the state."""

    dt: float
    command_bound: float                 # m
    command_rate_bound: float            # m/s
    disturbance_bound: float             # m
    feedback_bound: float                # m
    nonlinear_signal_bound: float        # m/s^2
    displacement_bound: float            # m
    velocity_bound: float                # m/s
    acceleration_bound: float            # m/s^2
    last_command: float                  # the command applied last [m]
    velocity: float                      # the Eq. 6 estimate of the last step [m/s]
    fusion: VelocityFusionKernelState


class SafetyMonitor:
    """Checks every step against the limits (module docstring); returns the first abort as a :class:`Trip`.

    Parameters
    ----------
    settings : SafetySettings
        Limits and detectors.
    dt : float
        Control period [s].
    switching_hz : float
        Switching frequency of the velocity fusion (Eq. 6).
    """

    def __init__(self, settings: SafetySettings, dt: float, switching_hz: float = 1.0) -> None:
        settings.validate(dt)
        self.settings = settings
        self.dt = dt
        self.indications: dict[str, Indication] = {}
        self._last_command = 0.0
        self._fusion = VelocityFusion(dt, switching_hz)
        self.velocity = 0.0
        lim = settings.limits
        # Pre-bound (index into the values, name, bound, unit, action): the checks run at 1 kHz in Python.
        self._inputs = [(i, n, lim[n].bound, lim[n].unit, lim[n].action)
                        for i, n in enumerate(INPUT_SIGNALS) if n in lim]
        self._outputs = [(i, n, lim[n].bound, lim[n].unit, lim[n].action)
                         for i, n in enumerate(OUTPUT_SIGNALS) if n in lim]
        #: the limits on the controller's diagnostics by diagnostic name; bound to places once it names them
        self._diagnostic_limits = {n[len(DIAGNOSTIC_PREFIX):]: lim[n] for n in lim if is_diagnostic(n)}
        self._diagnostic_checks: list = []
        self._growth = (GrowthDetector(max(1, round(settings.growth_window / dt)), settings.growth_factor,
                                       settings.growth_windows, settings.growth_floor)
                        if settings.growth_factor else None)
        # The bounds in signal order (inf: no limit), for the fast path of a step inside every limit (NaN fails it).
        inf = float('inf')
        self._in_bounds = tuple(lim[n].bound if n in lim else inf for n in INPUT_SIGNALS)
        self._out_bounds = tuple(lim[n].bound if n in lim else inf for n in OUTPUT_SIGNALS)

    def _check(self, checks, values: tuple[float, ...], step: int) -> Trip | None:
        """``values`` in the order of INPUT_SIGNALS or OUTPUT_SIGNALS."""
        for i, name, bound, unit, action in checks:
            v = values[i]
            if abs(v) <= bound:
                continue
            if not math.isfinite(v) or action == 'abort':
                return Trip(name, v, bound, unit, step)
            ind = self.indications.setdefault(name, Indication(first_step=step))
            ind.count += 1
            ind.peak = max(ind.peak, abs(v))
        return None

    def check_inputs(self, step: int, command: float, disturbance: float = 0.0, feedback: float = 0.0,
                     nonlinear_signal: float = 0.0) -> Trip | None:
        """Check what is about to be applied at ``step``; the command counts as applied unless it trips."""
        rate = (command - self._last_command) / self.dt
        b_cmd, b_rate, b_dist, b_fb, b_sigma = self._in_bounds
        if (abs(command) <= b_cmd and abs(rate) <= b_rate and abs(disturbance) <= b_dist and abs(feedback) <= b_fb
                and abs(nonlinear_signal) <= b_sigma and self._growth is None):
            self._last_command = command          # inside every limit: nothing to count or trip
            return None
        trip = self._check(self._inputs, (command, rate, disturbance, feedback, nonlinear_signal), step)
        if trip is None and self._growth is not None:
            peak = self._growth.update(feedback)
            if peak is not None:
                trip = Trip('feedback growth', peak, self.settings.growth_floor, 'm', step)
        if trip is None:
            self._last_command = command
        return trip

    def set_diagnostic_names(self, names) -> str | None:
        """The controller's diagnostics, in the order of its answers' values: the limits on them are checked from
        now on.

        Returns
        -------
        str or None
            The warning for the limits that name a diagnostic the controller does not report (a typo,
            ``diagnostic.dsp_error`` for ``disp_error``): such a limit guards nothing, and the warning names what
            the controller does report.
        """
        names = list(names)
        self._diagnostic_checks = [(i, DIAGNOSTIC_PREFIX + n, self._diagnostic_limits[n].bound, '',
                                    self._diagnostic_limits[n].action)
                                   for i, n in enumerate(names) if n in self._diagnostic_limits]
        unknown = [DIAGNOSTIC_PREFIX + n for n in self._diagnostic_limits if n not in names]
        if not unknown:
            return None
        reported = ', '.join(names) if names else 'none'
        return (f'--limit {", ".join(unknown)} guards nothing: the controller reports no such diagnostic '
                f'(its diagnostics: {reported})')

    @property
    def checks_diagnostics(self) -> bool:
        """Whether any limit is on a diagnostic the controller reports (then :meth:`check_diagnostics` is due)."""
        return bool(self._diagnostic_checks)

    def check_diagnostics(self, step: int, values: tuple[float, ...]) -> Trip | None:
        """Check the diagnostics of the answer about to be applied at ``step`` (after :meth:`check_inputs`)."""
        checks = [c for c in self._diagnostic_checks if c[0] < len(values)]
        return self._check(checks, values, step)

    def kernel_state(self) -> MonitorKernelState | None:
        """The fast path's bounds and state as its compiled form takes them (``safety_kernel.h``), or None with a
        growth detector or a limit on a diagnostic (not compiled)."""
        if self._growth is not None or self._diagnostic_limits:
            return None
        bounds = {f'{name}_bound': bound for name, bound in zip(INPUT_SIGNALS + OUTPUT_SIGNALS,
                                                                 self._in_bounds + self._out_bounds)}
        return MonitorKernelState(dt=self.dt, last_command=self._last_command, velocity=self.velocity,
                                  fusion=self._fusion.kernel_state(), **bounds)

    def check_outputs(self, step: int, displacement: float, acceleration: float) -> Trip | None:
        """Check the measured result of ``step`` (the velocity is estimated from both, Eq. 6)."""
        if math.isfinite(displacement) and math.isfinite(acceleration):
            self.velocity = velocity = self._fusion.update(displacement, acceleration)
        else:
            self.velocity = velocity = float('nan')
        b_disp, b_vel, b_acc = self._out_bounds
        if abs(displacement) <= b_disp and abs(velocity) <= b_vel and abs(acceleration) <= b_acc:
            return None
        return self._check(self._outputs, (displacement, velocity, acceleration), step)

    def indication_summary(self) -> str:
        """``'velocity x12 (peak 2.1 m/s, first at step 345)'``-style text of the indicated limits, or ''."""
        lim = self.settings.limits
        return '; '.join(f'{name} x{ind.count} (peak {ind.peak:.4g} {lim[name].unit}, first at step '
                         f'{ind.first_step})' for name, ind in self.indications.items())


class Watchdog:
    """Counts consecutive late answers of one peer; trips after ``limit_steps`` of them.

    Within the limit the plant holds the last value (or the controller's stand-in), as the issue's safety
    protocol asks; past it the experiment aborts.
    """

    def __init__(self, peer: str, limit_steps: int) -> None:
        self.peer = peer
        self.limit_steps = limit_steps
        self.consecutive = 0
        self.total = 0

    def update(self, late: bool) -> bool:
        """Record one step; return True when the limit is exceeded."""
        if late:
            self.consecutive += 1
            self.total += 1
        else:
            self.consecutive = 0
        return self.tripped

    @property
    def tripped(self) -> bool:
        """More consecutive late answers than the limit."""
        return self.consecutive > self.limit_steps

    def reason(self, step: int, dt: float) -> str:
        """Why the watchdog tripped."""
        return watchdog_reason([self], step, dt)


def watchdog_reason(tripped: list[Watchdog], step: int, dt: float) -> str:
    """Why the watchdogs in ``tripped`` (all tripped at ``step``) ended the run, the longest silence first.

    Peers can fall silent together (a killed process can hold up another one's transport for a while), so every
    peer that tripped is named: naming only the first one checked would point the user at the wrong node.
    """
    parts = [f'{w.peer} for {w.consecutive} consecutive steps '
             f'({w.consecutive * dt * 1e3:.0f} ms > {w.limit_steps * dt * 1e3:.0f} ms)'
             for w in sorted(tripped, key=lambda w: -w.consecutive)]
    return f'watchdog: no answer from {" and from ".join(parts)} at step {step}'


class NeutralRamp:
    """The command after an abort: from ``start`` to 0 over ``steps`` with a raised cosine.

    ``u_i = start (1 + cos(pi i / steps)) / 2`` for ``i = 1 .. steps``: it starts at the last applied input with
    zero slope and ends at neutral with zero slope, so the ramp adds no step and no velocity jump of its own.
    """

    def __init__(self, start: float, steps: int) -> None:
        if steps < 1:
            raise TableParameterError(f'the ramp needs >= 1 step, got {steps}')
        self.start = start if math.isfinite(start) else 0.0
        self.steps = steps
        self.i = 0

    @property
    def done(self) -> bool:
        """True once the ramp has reached neutral."""
        return self.i >= self.steps

    def next(self) -> float:
        """The input of the next ramp step."""
        self.i = min(self.i + 1, self.steps)
        return self.start * 0.5 * (1.0 + math.cos(math.pi * self.i / self.steps))
