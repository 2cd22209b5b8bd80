"""The offline simulation's step loop, compiled (``_offline_loop.c``): which cases it covers, and their state.

``simulation.simulate`` hands a case here first (and assembles the result of a run it finished). The compiled loop
covers the paper's cases: the table bare (NDE) or carrying the paper's SDOF in its state space (mounted), either
table fidelity, friction, sensor noise, the SDOF numerical structure with a linear or Eq. 11 (trilinear / bilinear)
spring, the NSBC or IBC controller (with or without error feedback) or a controller of the contract (a user's file
or entry point: its own ``update`` called each step, its answers checked as ``contract.parse_answer`` checks them),
and the interlocks' limits. It runs them with the Python cores' arithmetic, operation for operation, so its numbers
are theirs to the last bit (``test_compiled_loop.py``), about 100 times faster (a controller of the contract: its
own time, plus the loop's).

Not covered, and run by the Python loop: a shear building or an OpenSees model, a Bouc-Wen spring, a played-back
command, the feedback-growth detector, a limit on a controller's diagnostic, a physical table model; and any run in the step at which it would leave the fast path (a value
beyond a limit or not finite, the stroke): the compiled loop stops there and the case is run again in Python, which
trips, counts indications and ramps to neutral exactly as the graph's plant does.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from nsbc_controller.contract import ContractController, TableStateView
from nsbc_controller.controller import SignalBasedController, SignalBasedControllerKernelState
from numerical_structure.sdof import SDOFKernelState, SDOFStructure
from numerical_structure.velocity import VelocityFusion, VelocityFusionKernelState
from shake_table_experiment.case import Case
from table_plant.loop import ExperimentLoop
from table_plant.models import TablePlant, TablePlantKernelState
from table_plant.safety import MonitorKernelState

try:
    from shake_table_experiment import _offline_loop
except ImportError:          # a checkout that was not built (scripts/bootstrap builds it): the Python loop runs
    _offline_loop = None

#: The rows of the compiled loop's output, in order (the time histories of ``simulation``).
ROWS = ('acc', 'disp', 'cmd', 'ff', 'fb', 'ud', 'drift', 'fk', 'sigma', 'force')


@dataclass(frozen=True)
class LoopSpec:
    """What the compiled loop takes for one run: its fresh cores' kernel states and the run's prepared inputs."""

    steps: int
    nde: bool                                          # a numerical structure feeds the table back
    k0b: float                                         # u_d = f_d / k0b [N/m]
    initial_command: float                             # step 0's command [m]
    noise_displacement: list[float]                    # one value per step, or none
    noise_acceleration: list[float]
    plant: TablePlantKernelState
    monitor: MonitorKernelState
    controller: SignalBasedControllerKernelState | None    # None: a controller of the contract
    structure: SDOFKernelState | None = None           # NDE only
    structure_fusion: VelocityFusionKernelState | None = None
    #: a controller of the contract: its own ``update(step, state)`` and the state's type (``TableStateView``)
    contract_update: object | None = None
    state_type: type | None = None


def available() -> bool:
    """Whether the compiled loop is built (``scripts/bootstrap`` builds it)."""
    return _offline_loop is not None


def kernel_spec(case: Case, ref: np.ndarray, controller: object, plant: TablePlant, loop: ExperimentLoop,
                structure: object | None, fusion: VelocityFusion | None) -> LoopSpec | None:
    """What the compiled loop takes for this run, from its fresh cores; None when it does not cover the case.

    The cores are left untouched when the case is not covered; otherwise the plant's noise has been drawn for
    every step and they must not be run again.
    """
    if _offline_loop is None or not isinstance(controller, (SignalBasedController, ContractController)):
        return None
    contract = isinstance(controller, ContractController)
    control = None if contract else controller.kernel_state()
    monitor = loop.monitor.kernel_state()
    table = plant.kernel_state()
    if (control is None and not contract) or monitor is None or table is None:
        return None
    sdof = None
    if structure is not None:
        sdof = structure.kernel_state() if isinstance(structure, SDOFStructure) else None
        if sdof is None:
            return None
    noise_d, noise_a = plant.kernel_noise(ref.size)            # last: it draws the noise of the run
    return LoopSpec(steps=int(ref.size), nde=structure is not None, k0b=case.table.k0,
                    initial_command=float(loop.settings.initial_command), noise_displacement=noise_d,
                    noise_acceleration=noise_a, plant=table, monitor=monitor, controller=control, structure=sdof,
                    structure_fusion=fusion.kernel_state() if structure is not None else None,
                    contract_update=controller._update if contract else None,
                    state_type=TableStateView if contract else None)


@dataclass(frozen=True)
class KernelRun:
    """A run the compiled loop finished: its time histories (the keys of :data:`ROWS`) and counts."""

    series: dict[str, np.ndarray]
    wall_time: float                 # [s]
    yielded_steps: int               # of the structure (NDE) or of the plant's mounted SDOF
    update_time: float = 0.0         # [s] a controller of the contract's own update calls (0: a built-in)


def run_kernel(spec: LoopSpec) -> KernelRun | None:
    """Run ``spec`` in the compiled loop; None when it stopped before a step it does not cover (an interlock)."""
    n = spec.steps
    out = np.zeros((len(ROWS), n))
    t0 = time.perf_counter()
    done, plant_yielded, structure_yielded, update_s = _offline_loop.run(spec, out)
    wall = time.perf_counter() - t0
    if done < n:
        return None
    return KernelRun(series=dict(zip(ROWS, out)), wall_time=wall,
                     yielded_steps=structure_yielded if spec.nde else plant_yielded, update_time=update_s)
