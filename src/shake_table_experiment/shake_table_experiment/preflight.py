"""Pre-flight checks: everything that can be known to be wrong before the table moves.

Run by ``run_graph`` before any node starts or any file is written, so a failed check leaves nothing behind.
Each failure is one exception with one message naming the parameter or file and its allowed range.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nsbc_controller.registry import is_external
from numerical_structure.velocity import VelocityFusion
from shake_table_experiment.case import Case
from shake_table_experiment.choices import DT
from shake_table_experiment.errors import PreflightError
from shake_table_experiment.simulation import build_controller


@dataclass(frozen=True)
class Preflight:
    """What the checks established."""

    steps: int                  # steps that will run: the prepared reference, or the first ``duration`` s of it
    peak_command: float         # largest |prepared command| (the feed-forward) over those steps [m]
    peak_command_time: float    # when it occurs [s]
    command_bound: float        # the bound it was checked against [m]
    warnings: tuple[str, ...] = ()   # what the user should know before the table moves
    #: the prepared reference and the controller built for it (None: external), not stepped: ``simulate`` takes
    #: them as they are
    prepared: tuple[np.ndarray, object] | None = field(default=None, repr=False, compare=False)


def preflight(case: Case, duration: float | None = None) -> Preflight:
    """Check ``case`` before anything moves.

    Checks: the case's options; the table, structure, noise, controller and interlock parameters (positive masses
    and stiffnesses, damping >= 0, bands inside (0, Nyquist), delays >= 0 and whole steps); the record (read and
    prepared); limits that fit inside the stroke; and the prepared command (the feed-forward, which the run
    plays whatever the feedback does) over the part of the reference that will run: inside the command limit and
    the stroke, and changing no faster than the command-rate limit.

    Parameters
    ----------
    case : Case
        The case.
    duration : float, optional
        Only the first ``duration`` seconds of the reference will run.

    Raises
    ------
    CaseError, TablePlantError, StructureError, ControllerError, RecordError
        The first failed check, with its parameter or file and allowed range.
    """
    case.validate()
    if duration is not None and not duration > 0.0:
        raise PreflightError(f'duration must be > 0 s, got {duration}')
    case.table.validate(DT)
    case.structure_model.validate()
    if case.noise is not None:
        case.noise.validate()
    if case.model is not None:
        case.model.validate()
    case.safety.validate(DT)
    VelocityFusion(DT, case.velocity_switching_hz)
    if not 0.0 < case.stroke <= 10.0:
        raise PreflightError(f'stroke must be in (0, 10] m, got {case.stroke}')
    limits = case.safety.limits
    for name in ('displacement', 'command'):
        if limits[name].bound > case.stroke:
            raise PreflightError(f'limit_{name} {limits[name].bound:g} m is beyond the stroke {case.stroke:g} m: '
                                 f'it must be in (0, {case.stroke:g}] m')
    motion = case.reference()
    reference = motion.acceleration
    steps = int(reference.size) if duration is None else min(int(reference.size), int(round(duration / DT)))
    # validates the settings, builds K_sigma and the ff; an external controller is a node started by its user
    controller = None if is_external(case.controller) else build_controller(case, reference)
    ff = np.asarray(controller.feedforward)[:steps] if controller is not None else np.zeros(0)
    i = int(np.argmax(np.abs(ff))) if ff.size else 0
    peak = float(abs(ff[i])) if ff.size else 0.0
    bound = min(limits['command'].bound, case.stroke)
    part = f'the first {steps * DT:g} s of ' if steps < reference.size else ''
    if peak > bound:
        raise PreflightError(
            f'the prepared command of {part}the reference peaks at {peak * 1e3:.1f} mm at t = {i * DT:.3f} s, '
            f'beyond the command limit '
            f'{bound * 1e3:.1f} mm (limit_command, stroke {case.stroke * 1e3:.0f} mm): lower the amplitude to at '
            f'most {case.amplitude * bound / peak:.3f} or shorten the window')
    rate_limit = limits['command_rate']
    rates = np.abs(np.diff(np.concatenate([[0.0], ff]))) / DT if ff.size else np.zeros(0)
    j = int(np.argmax(rates)) if rates.size else 0
    if rates.size and rates[j] > rate_limit.bound and rate_limit.action == 'abort':
        raise PreflightError(
            f'the prepared command of {part}the reference changes at {rates[j]:.2f} m/s at t = {j * DT:.3f} s, '
            f'beyond the command-rate limit {rate_limit.bound:g} m/s (limit_command_rate): lower the amplitude to '
            f'at most {case.amplitude * rate_limit.bound / rates[j]:.3f}, shorten the run, or raise the limit '
            f'(--limit command_rate=...)')
    return Preflight(steps=steps, peak_command=peak, peak_command_time=i * DT, command_bound=bound,
                     warnings=tuple(motion.warnings), prepared=(reference, controller))
