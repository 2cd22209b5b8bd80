"""Single-degree-of-freedom structure on the table (paper Eq. 3 and 5, first line).

    m1 y1'' + f_d = 0,    f_d = c1 (y1' - y0') + f_k(delta),    delta = y1 - y0

The structure is driven by the table displacement y0 and velocity y0'. In an NDE these are the measured
displacement and the fused velocity estimate; in the plant's mounted mode the same equations are part of the
plant's state (see ``table_plant``), sharing :class:`StructureParameters` and the spring laws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from numerical_structure.errors import StructureParameterError
from numerical_structure.integrator import HoldIntegrator, HoldIntegratorKernelState
from numerical_structure.springs import LinearSpring, RestoringForce, TrilinearParameters, trilinear_spring
from numerical_structure.structure import StructureResponse
from shake_table_graph.schema import param
from shake_table_paper.values import STRUCTURE_C1, STRUCTURE_K1, STRUCTURE_M1


@dataclass(frozen=True)
class StructureParameters:
    """SDOF structure (defaults: paper Section 3.1, 2.17 Hz, 1 % damping).

    Attributes
    ----------
    m1 : float
        Mass [kg].
    c1 : float
        Damping coefficient [N s/m].
    k1 : float
        Initial stiffness [N/m].
    nonlinear : bool
        Use the trilinear spring of Eq. 11 (``trilinear``) instead of a linear one.
    trilinear : TrilinearParameters
        Elastic limits and stiffness ratios of Eq. 11; its k1 is replaced by ``k1``.
    """

    m1: float = param(STRUCTURE_M1, 'structure mass', 'kg', 1e-3, 1e6)
    c1: float = param(STRUCTURE_C1, 'structure damping', 'N s/m', 0.0, 1e9)
    k1: float = param(STRUCTURE_K1, 'structure initial stiffness', 'N/m', 1e-3, 1e12)
    nonlinear: bool = False
    trilinear: TrilinearParameters = field(default_factory=TrilinearParameters)

    def validate(self) -> None:
        """Raise StructureParameterError for a non-physical parameter."""
        if not self.m1 > 0.0:
            raise StructureParameterError(f'structure mass m1 must be > 0 kg, got {self.m1}')
        if not self.c1 >= 0.0:
            raise StructureParameterError(f'structure damping c1 must be >= 0 N s/m, got {self.c1}')
        if not self.k1 > 0.0:
            raise StructureParameterError(f'structure stiffness k1 must be > 0 N/m, got {self.k1}')
        if self.nonlinear:
            replace(self.trilinear, k1=self.k1).validate()

    @property
    def natural_frequency_hz(self) -> float:
        """Elastic natural frequency [Hz]."""
        return math.sqrt(self.k1 / self.m1) / (2.0 * math.pi)

    @property
    def damping_ratio(self) -> float:
        """Elastic damping ratio [-]."""
        return self.c1 / (2.0 * math.sqrt(self.k1 * self.m1))

    def make_spring(self) -> RestoringForce:
        """A fresh spring of this structure (linear, or Eq. 11 when ``nonlinear``)."""
        self.validate()
        if self.nonlinear:
            return trilinear_spring(replace(self.trilinear, k1=self.k1))
        return LinearSpring(self.k1)


@dataclass(frozen=True)
class SDOFKernelState:
    """An :class:`SDOFStructure` as its compiled step takes it (``sdof_kernel.h``)."""

    integrator: HoldIntegratorKernelState
    previous_displacement: float      # the table's displacement of the step before [m]
    previous_velocity: float          # and its velocity [m/s]
    c1: float                         # damping [N s/m]


class SDOFStructure:
    """SDOF structure of :class:`StructureParameters`, integrated by :class:`HoldIntegrator`.

    The table motion is taken as linear between the previous and the current samples (first-order hold).

    Parameters
    ----------
    params : StructureParameters
        The structure.
    dt : float
        Step [s].
    substeps : int
        Sub-steps of a step in which the spring yields.
    """

    def __init__(self, params: StructureParameters, dt: float, substeps: int = 10) -> None:
        params.validate()
        self.params = params
        m1, c1, k1 = params.m1, params.c1, params.k1
        self._spring = params.make_spring()
        # x = [y1, v1]; u = [y0, v0], ramping linearly over each step
        a = [[0.0, 1.0], [-k1 / m1, -c1 / m1]]
        b = [[0.0, 0.0], [k1 / m1, c1 / m1]]
        self._integrator = HoldIntegrator(a, b, dt, spring=self._spring, e=[0.0, -1.0 / m1],
                                          c_delta=[1.0, 0.0], d_delta=[-1.0, 0.0], substeps=substeps)
        self._y0 = 0.0
        self._v0 = 0.0

    @property
    def mass(self) -> float:
        return self.params.m1

    @property
    def storeys(self) -> int:
        return 1

    @property
    def yielded_steps(self) -> int:
        """Steps in which the spring yielded (each integrated with sub-steps)."""
        return self._integrator.yielded_steps

    def reset(self) -> None:
        self._integrator.reset()
        self._y0 = 0.0
        self._v0 = 0.0

    def close(self) -> None:
        pass

    def kernel_state(self) -> SDOFKernelState | None:
        """The structure as its compiled step takes it (``sdof_kernel.h``), or None when its spring has no compiled
        form (Bouc-Wen)."""
        integrator = self._integrator.kernel_state()
        if integrator is None:
            return None
        return SDOFKernelState(integrator=integrator, previous_displacement=self._y0, previous_velocity=self._v0,
                               c1=self.params.c1)

    def step(self, table_displacement: float, table_velocity: float,
             table_acceleration: float = 0.0) -> StructureResponse:
        """Advance one step (the acceleration is not needed: the table motion ramps over the step)."""
        y1, v1 = self._integrator.step((table_displacement, table_velocity),
                                       (self._y0, self._v0))
        self._y0 = table_displacement
        self._v0 = table_velocity
        drift = y1 - table_displacement
        fk = self._spring.stiffness * drift + self._spring.excess()
        force = self.params.c1 * (v1 - table_velocity) + fk
        return StructureResponse(force, drift, fk, (drift,), (force,), (-force / self.params.m1,))
