"""Offline numerical simulation: the pure cores composed step by step, with the graph's timing protocol.

At step k the plant applies the newest command and disturbance, advances 1 ms and reports its state; the
controller (and, in NDE mode, the numerical structure) answer that state with the values for step k + 1 - the
same protocol the ROS graph runs in lockstep, so a lockstep graph run reproduces this simulation.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from metrics.scores import Scores, score
from nsbc_controller.controller import PlaybackController, SignalBasedController
from numerical_structure.sdof import SDOFStructure
from numerical_structure.velocity import VelocityFusion
from shake_table_bringup.case import DT, Case
from table_plant.errors import StrokeLimitError
from table_plant.models import SensorNoise, TablePlant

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
    yielded_steps: int = 0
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
            'peak_drift': float(np.max(np.abs(self.drift))) if self.steps else 0.0,
            'peak_table_displacement': float(np.max(np.abs(self.displacement))) if self.steps else 0.0,
            'peak_command': float(np.max(np.abs(self.command))) if self.steps else 0.0,
            'peak_reference_acceleration': float(np.max(np.abs(self.reference))),
            'peak_table_acceleration': float(np.max(np.abs(self.acceleration))) if self.steps else 0.0,
            'yielded_steps': self.yielded_steps,
            'status': self.status,
            'reason': self.reason,
            'wall_time_s': self.wall_time,
            'real_time_factor': self.steps * DT / self.wall_time if self.wall_time > 0 else None,
            'settings': self.case.describe(),
        }


def build_plant(case: Case) -> TablePlant:
    """The table of ``case``: carrying the structure (mounted) or bare (NDE)."""
    structure = case.structure_model if case.mode == 'mounted' else None
    return TablePlant(case.table, DT, structure=structure, noise=case.noise or _NO_NOISE,
                      stroke=case.stroke, substeps=case.substeps)


def build_structure(case: Case) -> tuple[SDOFStructure, VelocityFusion]:
    """The NDE's numerical structure and its velocity estimator."""
    return (SDOFStructure(case.structure_model, DT, substeps=case.substeps),
            VelocityFusion(DT, case.velocity_switching_hz))


def build_controller(case: Case, reference: np.ndarray) -> SignalBasedController | PlaybackController:
    """The case's controller with its feed-forward prepared for ``reference`` (or the played-back command)."""
    if case.playback is not None:
        return PlaybackController(np.load(case.playback))
    return SignalBasedController(reference, case.linear_model(), case.controller_settings)



def simulate(case: Case, progress: Callable[[int, int], None] | None = None) -> SimulationResult:
    """Run ``case`` offline and score it (Eq. 12).

    Parameters
    ----------
    case : Case
        The case.
    progress : callable, optional
        Called as ``progress(step, total)`` about every simulated second.

    Returns
    -------
    SimulationResult
        Time histories up to the end of the reference, or up to a stroke-limit abort.
    """
    case.validate()
    ref = case.reference().acceleration
    n = ref.size
    plant = build_plant(case)
    controller = build_controller(case, ref)
    nde = case.mode == 'nde'
    if nde:
        structure, fusion = build_structure(case)
        k0b = case.table.k0
    # Python lists in the loop (a float into a list costs a third of a float into a numpy array), arrays after.
    out = {key: [0.0] * n for key in ('acc', 'disp', 'cmd', 'ff', 'fb', 'ud', 'drift', 'fk', 'sigma')}
    acc_out, disp_out, cmd_out = out['acc'], out['disp'], out['cmd']
    ff_out, fb_out, ud_out = out['ff'], out['fb'], out['ud']
    drift_out, fk_out, sigma_out = out['drift'], out['fk'], out['sigma']
    pending_cmd = controller.initial_commands()
    ff_pending = [0.0] * len(pending_cmd)
    fb_pending = [0.0] * len(pending_cmd)
    ud = 0.0
    status, reason = 'finished', ''
    steps_done = n
    t0 = time.perf_counter()
    for k in range(n):
        u = pending_cmd.pop(0)
        cmd_out[k] = u
        ff_out[k] = ff_pending.pop(0)
        fb_out[k] = fb_pending.pop(0)
        ud_out[k] = ud
        try:
            y = plant.step(u, ud)
        except StrokeLimitError as err:
            status, reason, steps_done = 'aborted', str(err), k
            break
        acc_out[k] = y.acceleration
        disp_out[k] = y.displacement
        parts = controller.update(k, y.acceleration)
        pending_cmd.append(parts.command)
        ff_pending.append(parts.feedforward)
        fb_pending.append(parts.feedback)
        sigma_out[k] = parts.nonlinear_signal
        if nde:
            velocity = fusion.update(y.displacement, y.acceleration)
            resp = structure.step(y.displacement, velocity)
            ud = resp.force / k0b
            drift_out[k] = resp.drift
            fk_out[k] = resp.restoring_force
        else:
            drift_out[k] = y.drift
            fk_out[k] = y.restoring_force
        if progress is not None and k % 1000 == 0:
            progress(k, n)
    wall = time.perf_counter() - t0
    out = {key: np.array(values) for key, values in out.items()}
    acc_out, disp_out, cmd_out = out['acc'], out['disp'], out['cmd']
    ff_out, fb_out, ud_out = out['ff'], out['fb'], out['ud']
    drift_out, fk_out, sigma_out = out['drift'], out['fk'], out['sigma']
    m = steps_done
    scored = m > 0 and bool(np.any(ref[:m] != 0.0))          # an identification run has no reference
    scores = score(ref[:m], acc_out[:m], DT) if scored else Scores(float('nan'), float('nan'), m)
    yielded = structure.yielded_steps if nde else plant.yielded_steps
    return SimulationResult(case=case, reference=ref[:m], acceleration=acc_out[:m], displacement=disp_out[:m],
                            command=cmd_out[:m], feedforward=ff_out[:m], feedback=fb_out[:m],
                            disturbance=ud_out[:m], drift=drift_out[:m], restoring_force=fk_out[:m],
                            nonlinear_signal=sigma_out[:m], scores=scores, wall_time=wall, status=status,
                            reason=reason, yielded_steps=yielded)
