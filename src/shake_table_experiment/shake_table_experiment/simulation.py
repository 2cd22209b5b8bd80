"""Offline numerical simulation: the pure cores composed step by step in the experiment loop of the graph.

The plant's :class:`~table_plant.loop.ExperimentLoop` runs the step protocol here exactly as in the ``table_plant``
node: at step k it applies the newest command and disturbance, advances 1 ms and reports its state; the controller
(and, in NDE mode, the numerical structure) answer that state with the values for step k + 1, called in this loop
instead of over ROS. The same interlocks, limits, ramp to neutral, reasons and exit statuses apply, so a lockstep
graph run reproduces this simulation and ``simulate --limit velocity=0.2`` aborts like ``run`` does.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from metrics.errors import SignalMismatchError
from metrics.scores import Scores, score
from nsbc_controller import registry
from nsbc_controller.contract import ContractController
from nsbc_controller.controller import PlaybackController, SignalBasedController
from nsbc_controller.errors import ControllerRuntimeError
from numerical_structure.errors import StructureRuntimeError
from numerical_structure.sdof import SDOFStructure, StructureParameters
from numerical_structure.structure import Structure
from numerical_structure.velocity import VelocityFusion
from shake_table_experiment.case import Case
from shake_table_experiment.choices import DT
from shake_table_experiment.errors import CaseError
from table_plant.backends import SimulatedTable
from table_plant.loop import EXIT_WATCHDOG, ExperimentLoop, LoopSettings, RunState
from table_plant.models import TablePlant
from table_plant.physical import PhysicalTable
from table_plant.noise import SensorNoise

_NO_NOISE = SensorNoise()


@dataclass
class SimulationResult:
    """Time histories and scores of one simulated case (SI units)."""

    case: Case
    reference: np.ndarray
    acceleration: np.ndarray          # measured table acceleration
    displacement: np.ndarray          # measured table displacement
    command: np.ndarray               # u applied at each step
    feedforward: np.ndarray
    feedback: np.ndarray
    disturbance: np.ndarray           # u_d applied at each step (NDE)
    drift: np.ndarray
    restoring_force: np.ndarray
    nonlinear_signal: np.ndarray
    scores: Scores
    wall_time: float
    status: str = 'finished'
    reason: str = ''
    exit_code: int = 0                # as the plant node's (table_plant.loop: 3 limit, 7 table, ...)
    ramp_displacement: np.ndarray = field(default_factory=lambda: np.zeros(0))   # the ramp to neutral after a trip
    yielded_steps: int | None = 0     # None: the structure model does not tell (OpenSees)
    storey_drifts: np.ndarray = field(default_factory=lambda: np.zeros((0, 1)))   # (steps, storeys) [m]
    storey_shears: np.ndarray = field(default_factory=lambda: np.zeros((0, 1)))   # (steps, storeys) [N]
    extra: dict = field(default_factory=dict)

    @property
    def steps(self) -> int:
        """Steps simulated."""
        return int(self.acceleration.size)

    def summary(self) -> dict:
        """JSON-ready summary: scores [%], peaks [SI], timing and the effective settings."""
        return {
            'S_t': self.scores.s_t,
            'S_f': self.scores.s_f,
            'steps': self.steps,
            'duration_s': self.steps * DT,
            # the largest drift of any storey (storey 1's is ``peak_storey_drifts[0]``)
            'peak_drift': (float(np.max(np.abs(self.storey_drifts))) if self.storey_drifts.size
                           else float(np.max(np.abs(self.drift))) if self.steps else 0.0),
            'peak_table_displacement': float(np.max(np.abs(np.concatenate([self.displacement,
                                                                           self.ramp_displacement]))))
            if self.steps or self.ramp_displacement.size else 0.0,
            'ramp_steps': int(self.ramp_displacement.size),
            'peak_command': float(np.max(np.abs(self.command))) if self.steps else 0.0,
            'peak_reference_acceleration': float(np.max(np.abs(self.reference))),
            'peak_table_acceleration': float(np.max(np.abs(self.acceleration))) if self.steps else 0.0,
            'yielded_steps': self.yielded_steps,
            'peak_storey_drifts': [float(v) for v in np.max(np.abs(self.storey_drifts), axis=0)]
            if self.storey_drifts.size else [],
            'status': self.status,
            'reason': self.reason,
            'exit_code': self.exit_code,
            'wall_time_s': self.wall_time,
            'real_time_factor': self.steps * DT / self.wall_time if self.wall_time > 0 else None,
            'settings': self.case.describe(),
            **self._controller_time(),
        }

    def _controller_time(self) -> dict:
        """A controller of the contract's own time per step (its ``update``, measured in the step loop) and, when it
        is longer than the period, the warning that on the 1 kHz clock its answers would be late."""
        out: dict = {}
        warnings = list(self.extra.get('warnings', []))      # the loop's (a limit that guards nothing)
        per_step = self.extra.get('controller_update_s_per_step')
        if per_step is not None:
            out['controller_update_us_per_step'] = per_step * 1e6
            if per_step > DT:
                warnings.append(f'{registry.answering_name(self.case.controller)} takes {per_step * 1e6:.0f} us a '
                                f'step on average, longer than the {DT * 1e6:.0f} us period: on the 1 kHz clock its '
                                'answers would be late - stood in for, then the watchdog ends the run after '
                                f'{self.case.safety.watchdog_steps} in a row')
        if warnings:
            out['warnings'] = warnings
        return out


def build_plant(case: Case) -> TablePlant | PhysicalTable:
    """The table of ``case``: carrying the structure (mounted: the paper's SDOF in its state space, a structure
    model file's structure coupled by partitioning) or bare (NDE); a physical table (``case.table_model``) carries
    every structure by partitioning."""
    structure = None
    if case.mode == 'mounted':
        definition = case.structure_definition()
        structure = case.structure_model if definition is None else definition.build(DT, case.substeps)
    if case.table_model is not None:
        if isinstance(structure, StructureParameters):
            structure = SDOFStructure(structure, DT, substeps=case.substeps)
        return PhysicalTable(case.table_model, DT, stroke=case.stroke, structure=structure)
    return TablePlant(case.table, DT, structure=structure, noise=case.noise or _NO_NOISE,
                      stroke=case.stroke, substeps=case.substeps)


def build_structure(case: Case) -> tuple[Structure, VelocityFusion]:
    """The NDE's numerical structure (the paper's SDOF, or the case's structure model file) and its velocity
    estimator."""
    definition = case.structure_definition()
    structure = (SDOFStructure(case.structure_model, DT, substeps=case.substeps) if definition is None
                 else definition.build(DT, case.substeps))
    return structure, VelocityFusion(DT, case.velocity_switching_hz)


def build_controller(case: Case, reference: np.ndarray) -> SignalBasedController | PlaybackController | \
        ContractController:
    """The case's controller for ``reference``: a built-in with its feed-forward prepared, a controller of the
    contract made by its ``make_controller`` (``nsbc_controller.registry``), or the played-back command."""
    if case.playback is not None:
        return PlaybackController(np.load(case.playback))
    if registry.is_builtin(case.controller):
        return SignalBasedController(reference, case.linear_model(), case.controller_settings)
    if registry.is_external(case.controller):
        raise CaseError('--controller external is a node of your own answering in the graph: it runs with '
                        'shake-table run (offline, give the controller as a .py file defining make_controller)')
    return registry.make(case.controller, case.controller_context(reference))



def simulate(case: Case, progress: Callable[[int, int], None] | None = None, compiled: bool = True,
             prepared: tuple[np.ndarray, object] | None = None) -> SimulationResult:
    """Run ``case`` offline through the experiment loop and score it (Eq. 12).

    Parameters
    ----------
    case : Case
        The case (its ``safety`` settings are the interlocks, as in a graph run).
    progress : callable, optional
        Called as ``progress(step, total)`` about every simulated second.
    compiled : bool
        Take the compiled step loop (``shake_table_experiment.compiled``) for a case it covers. Its numbers are the
        Python loop's to the last bit; a run that would trip an interlock is run again by the Python loop, which
        trips, ramps and reports as the graph does. False: the Python loop always.
    prepared : (ndarray, controller), optional
        The case's reference and its controller, built and not yet stepped (``Preflight.prepared``): not prepared
        a second time.

    Returns
    -------
    SimulationResult
        Time histories up to the end of the reference, or up to the step at which an interlock tripped (the ramp
        to neutral that follows is in ``ramp_displacement``).
    """
    case.validate()
    if case.settings.transport_steps != 1:
        raise CaseError(f'the experiment loop answers every state in the next step: transport_steps must be 1, '
                        f'got {case.settings.transport_steps}')
    ref, controller = prepared if prepared is not None else (case.reference().acceleration, None)
    parts = _parts(case, ref, controller)
    if compiled:
        from shake_table_experiment.compiled import kernel_spec, run_kernel
        spec = kernel_spec(case, ref, *parts)       # None: a case the compiled loop does not cover
        if spec is not None:
            run = run_kernel(spec)
            contract = isinstance(parts[0], ContractController)
            if contract:
                parts[0].close()
            if run is not None:
                if progress is not None:
                    progress(ref.size, ref.size)
                result = _compiled_result(case, ref, run.series, run.wall_time, run.yielded_steps)
                if contract:
                    result.extra['controller_update_s_per_step'] = run.update_time / ref.size
                return result
            # it stopped before an interlock, or a controller's answer it does not take: the run again, in
            # Python, with fresh cores (a controller of the contract made again by its make_controller)
            parts = _parts(case, ref)
    return _run_python(case, ref, progress, parts)


def _compiled_result(case: Case, ref: np.ndarray, series: dict[str, np.ndarray], wall: float,
                     yielded: int) -> SimulationResult:
    """The result of a run the compiled loop finished (its rows: ``compiled.ROWS``)."""
    n = ref.size
    if case.mode == 'nde':
        drifts, shears = series['drift'].reshape(-1, 1), series['force'].reshape(-1, 1)
    else:
        drifts, shears = np.zeros((0, 1)), np.zeros((0, 1))
    return assemble(case, ref, series, n, wall, status='finished', reason='reference exhausted', exit_code=0,
                    ramp=np.array([]), yielded=yielded, storey_drifts=drifts, storey_shears=shears)


def _parts(case: Case, ref: np.ndarray, controller: object | None = None):
    """The cores of one run, fresh: controller (``controller``, if given and not stepped), plant, the plant's
    experiment loop, and (NDE) the structure and its velocity estimator."""
    if controller is None:
        controller = build_controller(case, ref)     # first: an OpenSees structure's linearisation builds its model
    plant = build_plant(case)
    nde = case.mode == 'nde'
    loop = ExperimentLoop(SimulatedTable(plant), LoopSettings(
        steps=ref.size, dt=DT, nde=nde, clock='lockstep', safety=case.safety,
        initial_command=controller.initial_commands()[0], controller_name=registry.answering_name(case.controller)))
    structure, fusion = build_structure(case) if nde else (None, None)
    return controller, plant, loop, structure, fusion


def _run_python(case: Case, ref: np.ndarray, progress: Callable[[int, int], None] | None,
                parts: tuple) -> SimulationResult:
    """The step loop in Python, on the fresh cores of ``_parts``: every case, every interlock."""
    n = ref.size
    controller, plant, loop, structure, fusion = parts
    nde = structure is not None
    k0b = case.table.k0
    storeys: list[tuple[tuple[float, ...], tuple[float, ...]]] = []
    keep_storeys = storeys.append
    # Python lists in the loop (a float into a list costs a third of a float into a numpy array), arrays after.
    out = {key: [0.0] * n for key in ('acc', 'disp', 'cmd', 'ff', 'fb', 'ud', 'drift', 'fk', 'sigma')}
    acc_out, disp_out, cmd_out = out['acc'], out['disp'], out['cmd']
    ff_out, fb_out, ud_out = out['ff'], out['fb'], out['ud']
    drift_out, fk_out, sigma_out = out['drift'], out['fk'], out['sigma']
    ramp: list[float] = []
    ff = fb = 0.0                       # the parts of the command applied at the next step
    running, stopping = RunState.RUNNING, RunState.STOPPING
    tick = loop.tick
    command_answer = loop.command_answer
    update = controller.update
    timed = isinstance(controller, ContractController)     # a controller of the user's: its own time is measured
    warnings: list[str] = []
    update_s, clock = 0.0, time.perf_counter
    # the limits on the controller's diagnostics, once it names them (a built-in before the run, a controller of
    # the contract at its first answer: as the graph's plant hears them, ControllerSignals)
    names_pending = True
    loop.start(0.0)
    t0 = time.perf_counter()
    while loop.state is running or loop.state is stopping:
        rec = tick(0.0)
        if rec is None:                 # an interlock tripped on what was about to be applied
            continue
        k = rec.step
        y = rec.output
        if rec.interlocked:
            ramp.append(y.displacement)
            continue
        cmd_out[k] = rec.command
        ff_out[k] = ff
        fb_out[k] = fb
        ud_out[k] = rec.disturbance
        acc_out[k] = y.acceleration
        disp_out[k] = y.displacement
        if nde:
            velocity = fusion.update(y.displacement, y.acceleration)
            try:
                resp = structure.step(y.displacement, velocity, y.acceleration)
            except StructureRuntimeError as err:   # as the graph's plant on the structure node's fault report
                loop.trip(f'numerical_structure failed at step {k}: {err}', EXIT_WATCHDOG, 0.0)
                continue
            drift_out[k] = resp.drift
            fk_out[k] = resp.restoring_force
            keep_storeys((resp.drifts, resp.storey_shears))
        else:
            drift_out[k] = y.drift
            fk_out[k] = y.restoring_force
            if plant.carried_response is not None:
                keep_storeys((plant.carried_response.drifts, plant.carried_response.storey_shears))
        if loop.state is not running:   # finished, or tripped on what the table did: nothing more is answered
            continue
        # what the controller reads: the sensors, or the table model's own path to it (ControllerPath)
        acc, disp = ((y.acceleration, y.displacement) if y.controller_acceleration is None
                     else (y.controller_acceleration, y.controller_displacement))
        try:
            if timed:
                began = clock()
                parts = update(k, acc, disp, rec.command, rec.disturbance)
                update_s += clock() - began
            else:
                parts = update(k, acc, disp, rec.command, rec.disturbance)
        except ControllerRuntimeError as err:     # as the graph's plant on the controller node's fault report
            loop.trip(f'{loop.controller_name} failed at step {k}: {err}', EXIT_WATCHDOG, 0.0)
            continue
        ff, fb = parts.feedforward, parts.feedback
        sigma_out[k] = parts.nonlinear_signal
        if names_pending and getattr(controller, 'diagnostic_names', None) is not None:
            unguarded = loop.monitor.set_diagnostic_names(controller.diagnostic_names)
            if unguarded:
                warnings.append(unguarded)
            names_pending = False
        command_answer(k, parts.command, ff, parts.next_feedforward, fb, parts.nonlinear_signal, parts.diagnostics)
        if nde:
            loop.disturbance_answer(k, resp.force / k0b)
        if progress is not None and k % 1000 == 0:
            progress(k, n)
    wall = time.perf_counter() - t0
    if isinstance(controller, ContractController):
        controller.close()
    if nde:
        structure.close()
    elif plant.carried is not None:
        plant.carried.close()
    m = n if loop.trip_step is None else loop.trip_step
    out = {key: np.array(values[:m]) for key, values in out.items()}
    width = len(storeys[0][0]) if storeys else 1
    result = assemble(case, ref, out, m, wall, status=loop.state.name.lower(), reason=loop.reason,
                      exit_code=loop.exit_code, ramp=np.array(ramp),
                      yielded=structure.yielded_steps if nde else plant.yielded_steps,
                      storey_drifts=np.array([d for d, _ in storeys[:m]]).reshape(-1, width),
                      storey_shears=np.array([v for _, v in storeys[:m]]).reshape(-1, width))
    if timed and m:
        result.extra['controller_update_s_per_step'] = update_s / m
    if warnings:
        result.extra['warnings'] = warnings
    return result


def assemble(case: Case, ref: np.ndarray, out: dict[str, np.ndarray], m: int, wall: float, *, status: str,
             reason: str, exit_code: int, ramp: np.ndarray, yielded: int | None, storey_drifts: np.ndarray,
             storey_shears: np.ndarray) -> SimulationResult:
    """The result of a run of ``m`` steps from its time histories (``out``: the keys of the step loop), scored."""
    scored = m > 0 and bool(np.any(ref[:m] != 0.0))          # an identification run has no reference
    try:
        scores = score(ref[:m], out['acc'], DT) if scored else Scores(float('nan'), float('nan'), m)
    except SignalMismatchError:         # aborted within its first steps: too short to score (as the graph's summary)
        scores = Scores(float('nan'), float('nan'), m)
    return SimulationResult(case=case, reference=ref[:m], acceleration=out['acc'], displacement=out['disp'],
                            command=out['cmd'], feedforward=out['ff'], feedback=out['fb'],
                            disturbance=out['ud'], drift=out['drift'], restoring_force=out['fk'],
                            nonlinear_signal=out['sigma'], scores=scores, wall_time=wall, status=status,
                            reason=reason, exit_code=exit_code, ramp_displacement=ramp, yielded_steps=yielded,
                            storey_drifts=storey_drifts, storey_shears=storey_shears)
