"""Table models (paper Eq. 1-5) behind one ``step(command, disturbance)`` per control period.

Fidelity levels (``TableParameters.fidelity``):

``equivalent``
    The identified closed displacement loop as a mass-spring-damper, ``m0 y0'' + c0 y0' + k0 y0 = k0 w``
    (Eq. 2). A mounted structure adds its force ``f_d`` on the right (Eq. 3).
``inner-loop``
    An actuator/table plant ``m0 y0'' + ca y0' + ka y0 = ga v + f_d`` under the paper's inner PID
    ``C_i(s) = (0.25 s^2 + 5.2 s + 20) / (0.01 s^2 + s)`` acting on the displacement error filtered by
    ``50 2pi / (s + 50 2pi)`` (Section 4). ``ga, ca, ka`` were fitted so that the closed loop approximates Eq. 16
    (see ``INNER_LOOP_ACTUATOR``). A mounted structure's force acts on the table mass, while an NDE disturbance
    enters through the loop's reference: the difference the paper gives for Table 2 vs Table 3.

In both, what enters the loop, ``w = u + u_d``, passes a pure delay ``tau`` (a whole number of steps).

Sensor convention (docs/architecture.md, "Where the equations live"): the input is held over each step, so
the acceleration jumps at every step boundary. The simulated accelerometer reports the *average acceleration over
the step*, ``(v_end - v_start) / dt``, which is what a band-limited sensor path sampled once per step sees and
which ``nsbc_controller.linear_model`` uses for its model and inverse. The displacement is the end-of-step value.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from discrete_time.hold import tf2ss
from numerical_structure.errors import StructureRuntimeError
from numerical_structure.integrator import HoldIntegrator, HoldIntegratorKernelState
from numerical_structure.sdof import StructureParameters
from numerical_structure.structure import Structure, StructureResponse
from shake_table_graph.schema import param
from shake_table_paper.values import (ACTUAL_STRUCTURE_C1, ACTUAL_STRUCTURE_K1, ACTUAL_STRUCTURE_M1, ACTUAL_TABLE_C0,
                                      ACTUAL_TABLE_K0, ACTUAL_TABLE_M0, INNER_ERROR_FILTER_HZ, INNER_PID_DEN,
                                      INNER_PID_NUM, TABLE_C0, TABLE_DELAY, TABLE_K0, TABLE_M0)
from table_plant.errors import StrokeLimitError, TableParameterError
from table_plant.noise import SensorNoise

FIDELITIES = ('equivalent', 'inner-loop')

#: Actuator of the inner-loop level: gain ga [N per unit controller output], damping ca [N s/m], stiffness
#: ka [N/m] for a 200 kg table; least-squares fit of the closed loop to Eq. 16 over 0.1-50 Hz (magnitude within
#: ~10 % up to 20 Hz). The residual is real model error that identification (sysid) is there to measure.
INNER_LOOP_ACTUATOR = {'ga': 14888.66, 'ca': 5990.43, 'ka': 16681.89}


@dataclass(frozen=True)
class TableParameters:
    """Equivalent table of the displacement-controlled closed loop (defaults: bare table, Eq. 16).

    Attributes
    ----------
    m0 : float
        Table mass (with rigs) [kg].
    c0 : float
        Equivalent damping [N s/m].
    k0 : float
        Equivalent stiffness [N/m].
    delay : float
        Pure delay tau on what enters the loop [s]; a whole number of ``dt``.
    fidelity : str
        ``equivalent`` or ``inner-loop``.
    friction, friction_velocity : float
        Coulomb friction ``-friction * tanh(v / friction_velocity)`` on the table mass, evaluated at the start of
        each step and held over it (0 = none). It makes small motions relatively stiffer, the amplitude
        dependence the paper suspects between its 15 mm and 5 mm identifications.
    """

    m0: float = param(TABLE_M0, 'table mass', 'kg', 1e-3, 1e7)
    c0: float = param(TABLE_C0, 'equivalent table damping', 'N s/m', 0.0, 1e10)
    k0: float = param(TABLE_K0, 'equivalent table stiffness', 'N/m', 1e-3, 1e12)
    delay: float = param(TABLE_DELAY, 'pure delay of the table loop', 's', 0.0, 1.0)
    fidelity: str = param('equivalent', 'table model', choices=FIDELITIES)
    friction: float = param(0.0, 'Coulomb friction on the table (an amplitude-dependent nonlinearity)', 'N', 0.0,
                            1e7)
    friction_velocity: float = param(0.005, 'velocity over which the friction builds up, tanh(v / v_f)', 'm/s',
                                     1e-6, 10.0)

    def validate(self, dt: float) -> None:
        """Raise TableParameterError for a non-physical parameter."""
        if not self.m0 > 0.0:
            raise TableParameterError(f'table mass m0 must be > 0 kg, got {self.m0}')
        if not self.c0 >= 0.0:
            raise TableParameterError(f'table damping c0 must be >= 0 N s/m, got {self.c0}')
        if not self.k0 > 0.0:
            raise TableParameterError(f'table stiffness k0 must be > 0 N/m, got {self.k0}')
        if self.friction < 0.0 or not self.friction_velocity > 0.0:
            raise TableParameterError(f'friction must be >= 0 N with friction_velocity > 0 m/s, got '
                                      f'{self.friction}, {self.friction_velocity}')
        if self.fidelity not in FIDELITIES:
            raise TableParameterError(f'fidelity must be one of {FIDELITIES}, got {self.fidelity!r}')
        delay_steps(self.delay, dt)

    @property
    def natural_frequency_hz(self) -> float:
        """omega_0b / 2 pi [Hz]."""
        return math.sqrt(self.k0 / self.m0) / (2.0 * math.pi)

    @property
    def damping_ratio(self) -> float:
        """zeta_0b [-]."""
        return self.c0 / (2.0 * math.sqrt(self.k0 * self.m0))


#: The table carrying the steel structure of paper Section 4.2 (parameters behind Eq. 17).
ACTUAL_TABLE = TableParameters(m0=ACTUAL_TABLE_M0, c0=ACTUAL_TABLE_C0, k0=ACTUAL_TABLE_K0)
#: The steel structure of paper Section 4.2.
ACTUAL_STRUCTURE = StructureParameters(m1=ACTUAL_STRUCTURE_M1, c1=ACTUAL_STRUCTURE_C1, k1=ACTUAL_STRUCTURE_K1)


def delay_steps(delay: float, dt: float) -> int:
    """Number of steps of a pure delay; raise TableParameterError unless it is a whole number >= 0."""
    if delay < 0.0:
        raise TableParameterError(f'delay must be >= 0 s, got {delay}')
    n = round(delay / dt)
    if abs(n * dt - delay) > 1e-9:
        raise TableParameterError(f'delay {delay} s is not a whole number of steps of {dt} s')
    return int(n)


@dataclass
class TableOutput:
    """Result of one step."""

    displacement: float          # measured y0 at the end of the step [m]
    acceleration: float          # measured mean y0'' over the step [m/s^2]
    true_displacement: float     # noise-free y0 [m]
    true_acceleration: float     # noise-free mean y0'' [m/s^2]
    velocity: float              # true y0' at the end of the step [m/s] (not a measurement)
    structure_force: float       # f_d of a mounted structure at the end of the step [N]
    drift: float                 # drift of a mounted structure [m]
    restoring_force: float       # f_k of a mounted structure [N]
    #: what the controller reads when its path differs from the sensors' (table_plant.physical.ControllerPath);
    #: None: it reads ``acceleration`` and ``displacement``
    controller_acceleration: float | None = None
    controller_displacement: float | None = None


class _NoiseSource:
    """Draws seeded noise in blocks, so the per-step cost is an index."""

    _BLOCK = 4096

    def __init__(self, noise: SensorNoise) -> None:
        self._noise = noise
        self._rng = np.random.default_rng(noise.seed)
        self._i = self._BLOCK
        self._d: list[float] = []
        self._a: list[float] = []
        self.enabled = noise.displacement_std > 0.0 or noise.acceleration_std > 0.0

    def _draw_block(self) -> None:
        block = self._rng.standard_normal((2, self._BLOCK))
        self._d = (block[0] * self._noise.displacement_std).tolist()
        self._a = (block[1] * self._noise.acceleration_std).tolist()
        self._i = 0

    def next(self) -> tuple[float, float]:
        if self._i >= self._BLOCK:
            self._draw_block()
        i = self._i
        self._i += 1
        return self._d[i], self._a[i]

    def take(self, n: int) -> tuple[list[float], list[float]]:
        """The next ``n`` draws at once (the same values ``next`` would give), displacement and acceleration."""
        d: list[float] = []
        a: list[float] = []
        while len(d) < n:
            if self._i >= self._BLOCK:
                self._draw_block()
            j = min(self._BLOCK, self._i + n - len(d))
            d += self._d[self._i:j]
            a += self._a[self._i:j]
            self._i = j
        return d, a


def _state_space(table: TableParameters, structure: StructureParameters | None):
    """Continuous (A, B, e, c_delta) with x = [y0, v0, (y1, v1), (controller states)] and u = [w, force]."""
    m0, c0, k0 = table.m0, table.c0, table.k0
    if table.fidelity == 'equivalent':
        # m0 y0'' + c0 y0' + k0 y0 = k0 w (+ f_d)
        a = np.array([[0.0, 1.0], [-k0 / m0, -c0 / m0]])
        b = np.array([[0.0], [k0 / m0]])
    else:
        ga, ca, ka = (INNER_LOOP_ACTUATOR[key] for key in ('ga', 'ca', 'ka'))
        # Controller C_i(s) L(s) from the error e = w - y0, as a state space (xc), output v drives the actuator.
        wf = 2.0 * np.pi * INNER_ERROR_FILTER_HZ
        num = np.polymul(INNER_PID_NUM, [wf])
        den = np.polymul(INNER_PID_DEN, [1.0, wf])
        ac, bc, cc, dc = tf2ss(num, den)
        nc = ac.shape[0]
        a = np.zeros((2 + nc, 2 + nc))
        b = np.zeros((2 + nc, 1))
        a[0, 1] = 1.0
        # m0 y0'' = -ca v0 - ka y0 + ga (cc xc + dc (w - y0))
        a[1, 0] = (-ka - ga * dc[0, 0]) / m0
        a[1, 1] = -ca / m0
        a[1, 2:] = ga * cc[0] / m0
        b[1, 0] = ga * dc[0, 0] / m0
        a[2:, 2:] = ac
        a[2:, 0] = -bc[:, 0]
        b[2:, 0] = bc[:, 0]
    force = np.zeros((a.shape[0], 1))
    force[1, 0] = 1.0 / m0                    # a force on the table mass (friction)
    b = np.hstack([b, force])
    n = a.shape[0]
    if structure is None:
        return a, b, None, None
    # Insert (y1, v1) after (y0, v0); the structure force f_d acts on the table mass.
    m1, c1, k1 = structure.m1, structure.c1, structure.k1
    big = np.zeros((n + 2, n + 2))
    idx = [0, 1] + list(range(4, n + 2))
    big[np.ix_(idx, idx)] = a
    bb = np.zeros((n + 2, b.shape[1]))
    bb[idx, :] = b
    # f_d = c1 (v1 - v0) + k1 (y1 - y0) + q
    big[1, 0] += -k1 / m0
    big[1, 1] += -c1 / m0
    big[1, 2] += k1 / m0
    big[1, 3] += c1 / m0
    big[2, 3] = 1.0
    big[3, 0] = k1 / m1
    big[3, 1] = c1 / m1
    big[3, 2] = -k1 / m1
    big[3, 3] = -c1 / m1
    e = np.zeros(n + 2)
    e[1] = 1.0 / m0
    e[3] = -1.0 / m1
    c_delta = np.zeros(n + 2)
    c_delta[0] = -1.0
    c_delta[2] = 1.0
    return big, bb, e, c_delta


def step_carried(plant, y0: float, v0: float, acc: float) -> tuple[float, float, float]:
    """Advance the structure a table plant carries by partitioning (``plant.carried``) under the table's motion of
    this step; its base shear acts on the table from the next step (``plant._fd``). Returns the force, drift and
    restoring force. A structure that fails is kept in ``plant.carried_error`` and the error raised: the table has
    moved and goes on (to neutral, by the interlock) under the last base shear, the structure is not stepped again.
    """
    try:
        resp = plant.carried.step(y0, v0, acc)
    except StructureRuntimeError as err:
        plant.carried_error = err
        raise
    plant.carried_response = resp
    plant._fd = resp.force
    return resp.force, resp.drift, resp.restoring_force


@dataclass(frozen=True)
class TablePlantKernelState:
    """A :class:`TablePlant` (bare, or carrying the paper's SDOF in its state space) as its compiled step takes it
    (``models_kernel.h``)."""

    integrator: HoldIntegratorKernelState
    carries_sdof: bool                   # x = [y0, v0, y1, v1, ...]: the drift and restoring force are reported
    delay_line: tuple[float, ...]        # the commands in the table's delay, oldest first [m]
    friction: float                      # Coulomb force [N]
    friction_velocity: float             # its tanh regularisation velocity [m/s]
    stroke: float                        # [m]
    dt: float                            # [s]
    step_index: int                      # steps taken


class TablePlant:
    """The table (optionally carrying a structure) advanced one control period per :meth:`step`.

    Parameters
    ----------
    table : TableParameters
        Equivalent table and fidelity level.
    dt : float
        Control period [s] (1 ms).
    structure : StructureParameters or Structure, optional
        A structure mounted on the table: the paper's SDOF in the plant's state space (Eq. 3, exact), or any
        :class:`~numerical_structure.structure.Structure` (a shear building, an OpenSees model) coupled by
        partitioning: each step the table is advanced under the base shear of the step before, then the structure
        under the table's motion. Without it the table is bare (Eq. 5, NDE).
    noise : SensorNoise
        Measurement noise.
    stroke : float
        Stroke limit [m]: a step ending beyond it raises :class:`StrokeLimitError`.
    substeps : int
        Sub-steps of a step in which the mounted structure's spring yields.
    """

    def __init__(self, table: TableParameters, dt: float = 0.001,
                 structure: StructureParameters | Structure | None = None, noise: SensorNoise = SensorNoise(),
                 stroke: float = 0.3, substeps: int = 10) -> None:
        table.validate(dt)
        noise.validate()
        if not stroke > 0.0:
            raise TableParameterError(f'stroke must be > 0 m, got {stroke}')
        self.table = table
        #: a carried structure of its own (partitioned coupling), and its latest response
        self.carried: Structure | None = None
        self.carried_response: StructureResponse | None = None
        self.carried_error: StructureRuntimeError | None = None
        self._fd = 0.0
        if structure is not None and not isinstance(structure, StructureParameters):
            self.carried, structure = structure, None
        self.structure = structure
        self.dt = dt
        self.stroke = stroke
        a, b, e, c_delta = _state_space(table, structure)
        spring = structure.make_spring() if structure is not None else None
        self._spring = spring
        self._integrator = HoldIntegrator(a, b, dt, spring=spring, e=e, c_delta=c_delta, substeps=substeps)
        self._nd = delay_steps(table.delay, dt)
        self._line: deque[float] = deque([0.0] * self._nd)
        self._noise = _NoiseSource(noise)
        self.step_index = 0
        # Read once: the step runs 1000 times a second of experiment.
        self._friction = (table.friction, table.friction_velocity)
        self._c1 = structure.c1 if structure is not None else 0.0

    @property
    def yielded_steps(self) -> int:
        """Steps in which the mounted spring (or the carried structure) yielded."""
        if self.carried is not None:
            return self.carried.yielded_steps
        return self._integrator.yielded_steps

    def close(self) -> None:
        """Release a carried structure (an OpenSees model)."""
        if self.carried is not None:
            self.carried.close()

    def kernel_state(self) -> TablePlantKernelState | None:
        """The plant as its compiled step takes it (``models_kernel.h``); None when it has no compiled form (a
        carried structure, a spring without one)."""
        integrator = self._integrator.kernel_state() if self.carried is None else None
        if integrator is None:
            return None
        return TablePlantKernelState(integrator=integrator, carries_sdof=self.structure is not None,
                                     delay_line=tuple(self._line), friction=self._friction[0],
                                     friction_velocity=self._friction[1], stroke=self.stroke, dt=self.dt,
                                     step_index=self.step_index)

    def kernel_noise(self, steps: int) -> tuple[list[float], list[float]]:
        """The measurement noise of the next ``steps`` steps (displacement, acceleration), drawn now as
        :meth:`step` would draw it - the plant must not be stepped after; two empty lists without noise."""
        return self._noise.take(steps) if self._noise.enabled else ([], [])

    def step(self, command: float, disturbance: float = 0.0) -> TableOutput:
        """Advance one period with ``command`` u and NDE ``disturbance`` u_d [m] entering the (delayed) loop.

        Returns
        -------
        TableOutput
            Measured and true signals at the end of the step.

        Raises
        ------
        StrokeLimitError
            The displacement at the end of the step is beyond ``stroke``.
        StructureRuntimeError
            The carried structure failed in this step (it is not stepped again).
        """
        line = self._line
        line.append(command + disturbance)
        w = line.popleft()
        integ = self._integrator
        v_start = integ.x[1]
        f_max, f_velocity = self._friction
        friction = -f_max * math.tanh(v_start / f_velocity) if f_max else 0.0
        x = integ.step((w, friction + self._fd))
        y0 = x[0]
        acc = (x[1] - v_start) / self.dt
        k = self.step_index
        self.step_index = k + 1
        if not -self.stroke <= y0 <= self.stroke:
            raise StrokeLimitError(k, y0, self.stroke)
        fd = drift = fk = 0.0
        if self.structure is not None:
            drift = x[2] - y0
            spring = self._spring
            fk = spring.stiffness * drift + spring.excess()
            fd = self._c1 * (x[3] - x[1]) + fk
        elif self.carried is not None and self.carried_error is None:
            fd, drift, fk = step_carried(self, y0, x[1], acc)
        nd, na = self._noise.next() if self._noise.enabled else (0.0, 0.0)
        return TableOutput(displacement=y0 + nd, acceleration=acc + na, true_displacement=y0,
                           true_acceleration=acc, velocity=x[1], structure_force=fd, drift=drift,
                           restoring_force=fk)
