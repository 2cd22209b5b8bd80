"""A physical model of an electrodynamic shake table: the table the controller really drives (docs/fidelity.md).

The paper's table models (``table_plant.models``: the equivalent closed loop of Eq. 2/5 and the inner-loop level)
are linear and noiseless at the controller's side. A real table adds, each a separately switchable part here:

``actuator``
    The electrodynamic actuator: a moving coil of resistance ``R`` and inductance ``L`` with force constant
    ``Kf`` (force ``Kf i``, back-EMF ``Kf v0``), driven by an amplifier in current mode (a current loop of gain
    ``current_loop_gain`` [V/A]) or voltage mode, with its voltage and current limits. Off: the ideal force source
    of the inner-loop level: ``ga = Kf * amplifier_gain`` times the inner controller's output.
``friction``
    Guide friction on the table mass: Stribeck, ``-(Fc + (Fs - Fc) exp(-(v/vs)^2)) tanh(v/v_reg) - b v``.
``accelerometer``, ``displacement_sensor``, ``converter``
    What the controller measures: the servo accelerometer's band (a second-order low-pass), sensitivity error,
    noise floor and mains pickup,
    the magnetostrictive transducer's measurement cycle, resolution and noise, and the converters' latency (whole
    steps) and resolution (quantisation).
``vibration``
    A table (plate) mode above 20 Hz, driven by the actuator force and seen by the accelerometer on the table.

The table's own displacement loop is the paper's (Section 4): the PID ``C_i(s)`` on the error filtered at 50 Hz,
acting on the true displacement (an analogue loop inside the table's controller); what enters it, ``w = u + u_d``,
passes the table's pure delay. The continuous linear part (table, coil, mode, inner controller) is advanced
exactly (zero-order hold) over ``substeps`` sub-steps of each 1 ms step; the nonlinear parts - the amplifier's
limits, friction - are evaluated at each sub-step's start and held over it.

:func:`read_table_model` reads a model file (YAML, ``--table-model FILE``); :class:`PhysicalTable` is the core,
with the ``step(command, disturbance)`` of :class:`~table_plant.models.TablePlant`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from discrete_time.hold import tf2ss, zoh
from numerical_structure.errors import StructureRuntimeError
from numerical_structure.structure import Structure, StructureResponse
from shake_table_graph.schema import PARAM, param
from shake_table_paper.values import INNER_ERROR_FILTER_HZ, INNER_PID_DEN, INNER_PID_NUM, TABLE_DELAY, TABLE_M0
from table_plant.errors import StrokeLimitError, TableModelError, TableParameterError
from table_plant.models import INNER_LOOP_ACTUATOR, TableOutput, delay_steps, step_carried

#: The format tag of a table model file.
FORMAT = 'shake-table-table-model/1'
AMPLIFIER_MODES = ('current', 'voltage')


@dataclass(frozen=True)
class Actuator:
    """The electrodynamic actuator and its amplifier (off: the inner-loop level's ideal force source)."""

    enabled: bool = True
    mode: str = param('current', 'amplifier mode', choices=AMPLIFIER_MODES)
    force_constant: float = param(60.0, 'force constant Kf (force per current, and back-EMF per velocity)',
                                  'N/A', 1.0, 1000.0)
    resistance: float = param(1.0, 'coil resistance R', 'ohm', 0.01, 100.0)
    inductance: float = param(5e-3, 'coil inductance L', 'H', 1e-5, 1.0)
    amplifier_gain: float = param(INNER_LOOP_ACTUATOR['ga'] / 60.0, 'amplifier gain: current (current mode) or '
                                  'voltage (voltage mode) per unit of the inner controller\'s output', 'A or V',
                                  1e-3, 1e6)
    current_loop_gain: float = param(50.0, 'current mode: the amplifier\'s current-loop gain (bandwidth about '
                                     '(gain + R) / (2 pi L))', 'V/A', 0.0, 1e5)
    voltage_limit: float = param(150.0, 'largest amplifier output voltage', 'V', 1.0, 1e4)
    current_limit: float = param(100.0, 'largest coil current (the amplifier\'s limit)', 'A', 0.1, 1e4)


@dataclass(frozen=True)
class Friction:
    """Guide friction (Stribeck)."""

    enabled: bool = True
    coulomb: float = param(10.0, 'Coulomb friction Fc', 'N', 0.0, 1e5)
    static: float = param(15.0, 'static (breakaway) friction Fs >= Fc', 'N', 0.0, 1e5)
    stribeck_velocity: float = param(0.01, 'Stribeck velocity vs', 'm/s', 1e-5, 10.0)
    viscous: float = param(0.0, 'viscous friction b', 'N s/m', 0.0, 1e6)
    regularisation: float = param(1e-3, 'velocity over which the friction builds up, tanh(v / v_reg)', 'm/s', 1e-6,
                                  1.0)


@dataclass(frozen=True)
class Accelerometer:
    """The table's servo accelerometer."""

    enabled: bool = True
    bandwidth_hz: float = param(300.0, 'natural frequency of its second-order low-pass', 'Hz', 1.0, 1e4)
    damping: float = param(0.7, 'damping ratio of its low-pass', '', 0.05, 5.0)
    noise_rms: float = param(0.02, 'white noise at 1 kHz sampling (standard deviation)', 'm/s^2', 0.0, 10.0)
    sensitivity: float = param(1.0, 'measured per true acceleration: the error of the sensitivity the converter '
                               'is set to (a calibration error; data sheets give +-1 to +-5 %)', '', 0.5, 1.5)
    hum_rms: float = param(0.0, 'mains pickup on the signal: a sine of this rms', 'm/s^2', 0.0, 10.0)
    hum_hz: float = param(60.0, 'frequency of the mains pickup (50 Hz in eastern Japan and Europe, 60 Hz in '
                          'western Japan and America)', 'Hz', 40.0, 70.0)


@dataclass(frozen=True)
class DisplacementSensor:
    """The table's magnetostrictive displacement transducer."""

    enabled: bool = True
    cycle: float = param(1e-3, 'measurement cycle: a new value every cycle, held between (a whole number of '
                         '1 ms steps)', 's', 1e-3, 0.1)
    resolution: float = param(1e-6, 'resolution (quantisation step)', 'm', 0.0, 1e-2)
    noise_rms: float = param(2e-6, 'white noise (standard deviation)', 'm', 0.0, 1e-2)


@dataclass(frozen=True)
class Converter:
    """The converters between the table's sensors and the controller."""

    enabled: bool = True
    latency_steps: int = param(1, 'latency of the measurements reaching the controller', 'steps', 0, 20)
    acceleration_resolution: float = param(20.0 / 2**15, 'quantisation step of the acceleration (16 bit over '
                                           '+-20 m/s^2)', 'm/s^2', 0.0, 1.0)
    displacement_resolution: float = param(0.3 / 2**15, 'quantisation step of the displacement (16 bit over '
                                           '+-0.3 m)', 'm', 0.0, 1e-2)


@dataclass(frozen=True)
class Vibration:
    """A table (plate) mode above 20 Hz seen by the accelerometer."""

    enabled: bool = True
    frequency_hz: float = param(80.0, 'natural frequency of the mode', 'Hz', 20.0, 2000.0)
    damping: float = param(0.02, 'damping ratio of the mode', '', 1e-4, 1.0)
    participation: float = param(0.05, 'modal participation: mode acceleration per rigid-body acceleration of '
                                 'the actuator force', '', 0.0, 2.0)


@dataclass(frozen=True)
class ControllerPath:
    """What lies between the sensors and the controller alone (its conditioning and its own converter): the
    controller reads the measurements through it, while the scored signals and the NDE's structure read the
    sensors. Off by default (the paper's table: one path)."""

    enabled: bool = False
    acceleration_latency_steps: int = param(0, 'extra latency of the acceleration the controller reads', 'steps',
                                            0, 50)
    acceleration_lowpass_hz: float = param(0.0, 'corner of a first-order low-pass on the acceleration the '
                                           'controller reads (0 = none)', 'Hz', 0.0, 500.0)
    displacement_latency_steps: int = param(0, 'extra latency of the displacement the controller reads', 'steps',
                                            0, 50)


@dataclass(frozen=True)
class DisturbancePath:
    """The NDE's disturbance ``u_d`` on its way into the table loop: a latency of its own, before the table's delay
    that it shares with the command. Off by default."""

    enabled: bool = False
    latency_steps: int = param(0, 'extra latency of the disturbance entering the table loop', 'steps', 0, 50)


@dataclass(frozen=True)
class TableModel:
    """A physical table (module docstring): the mass and suspension, the table's delay, and each effect."""

    name: str = 'physical table'
    mass: float = param(TABLE_M0, 'moving mass: table, rigs and coil', 'kg', 1.0, 1e6)
    suspension_stiffness: float = param(INNER_LOOP_ACTUATOR['ka'], 'centering stiffness of the suspension', 'N/m',
                                        0.0, 1e9)
    suspension_damping: float = param(INNER_LOOP_ACTUATOR['ca'], 'damping of the suspension and the table',
                                      'N s/m', 0.0, 1e8)
    delay: float = param(TABLE_DELAY, 'pure delay of what enters the table loop (a whole number of steps)', 's',
                         0.0, 0.1)
    substeps: int = param(10, 'sub-steps of the integration per 1 ms step', '', 1, 200)
    seed: int = param(0, 'seed of the sensors\' noise', '', 0, 2**31 - 1)
    actuator: Actuator = field(default_factory=Actuator)
    friction: Friction = field(default_factory=Friction)
    accelerometer: Accelerometer = field(default_factory=Accelerometer)
    displacement_sensor: DisplacementSensor = field(default_factory=DisplacementSensor)
    converter: Converter = field(default_factory=Converter)
    vibration: Vibration = field(default_factory=Vibration)
    controller_path: ControllerPath = field(default_factory=ControllerPath)
    disturbance_path: DisturbancePath = field(default_factory=DisturbancePath)

    #: The switchable effects, by their key in a model file.
    EFFECTS = ('actuator', 'friction', 'accelerometer', 'displacement_sensor', 'converter', 'vibration',
               'controller_path', 'disturbance_path')
    #: The effects that are paths between the table and the controller or the structure, not parts of the table.
    PATHS = ('controller_path', 'disturbance_path')

    def only(self, *effects: str) -> TableModel:
        """This model with only ``effects`` switched on (none: the inner-loop level, noiseless)."""
        unknown = set(effects) - set(self.EFFECTS)
        if unknown:
            raise TableModelError(f'no effect {", ".join(sorted(unknown))}; effects: {", ".join(self.EFFECTS)}')
        return replace(self, **{e: replace(getattr(self, e), enabled=e in effects) for e in self.EFFECTS})

    def silent(self) -> TableModel:
        """This model with its sensors' noise and hum off (their band, sensitivity, cycle, resolution and latency
        kept)."""
        return replace(self, accelerometer=replace(self.accelerometer, noise_rms=0.0, hum_rms=0.0),
                       displacement_sensor=replace(self.displacement_sensor, noise_rms=0.0))

    def enabled_effects(self) -> tuple[str, ...]:
        """The effects switched on."""
        return tuple(e for e in self.EFFECTS if getattr(self, e).enabled)

    def describe(self) -> dict:
        """The model as a model file holds it (for summaries and ``case.json``)."""
        out: dict[str, Any] = {'format': FORMAT}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = ({g.name: getattr(value, g.name) for g in fields(value)}
                           if f.name in self.EFFECTS else value)
        return out


# -- reading a model file ----------------------------------------------------------------------------------------
def _value(path: Path, where: str, value: Any, default: Any, info) -> Any:
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise TableModelError(f'{path}: {where} must be true or false, got {value!r}')
        return value
    if info is not None and info.choices:
        if value not in info.choices:
            raise TableModelError(f'{path}: {where} must be one of {", ".join(info.choices)}, got {value!r}')
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise TableModelError(f'{path}: {where} must be a string, got {value!r}')
        return value
    if isinstance(value, str):            # PyYAML (YAML 1.1) reads 1.0e5 as a string
        try:
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise TableModelError(f'{path}: {where} must be a finite number, got {value!r}')
    if isinstance(default, int) and value != int(value):
        raise TableModelError(f'{path}: {where} must be a whole number, got {value!r}')
    if info is not None:
        low, high = info.low, info.high
        if (low is not None and value < low) or (high is not None and value > high):
            unit = f' {info.unit}' if info.unit else ''
            raise TableModelError(f'{path}: {where} = {value:g}{unit} is outside [{low:g}, {high:g}]{unit} '
                                  f'({info.description})')
    return int(value) if isinstance(default, int) else float(value)


def _section(path: Path, where: str, cls, data: Any):
    if not isinstance(data, dict):
        raise TableModelError(f'{path}: {where} must be a mapping of {cls.__name__} fields, got {data!r}')
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise TableModelError(f'{path}: {where}: unknown field(s) {", ".join(unknown)}; allowed: '
                              f'{", ".join(known)}')
    values = {}
    for name, value in data.items():
        f = known[name]
        default = f.default if not callable(f.default_factory) else None
        values[name] = _value(path, f'{where}.{name}' if where else name, value, default, f.metadata.get(PARAM))
    return cls(**values)


def read_table_model(path: str | Path) -> TableModel:
    """Read a table model file (YAML: ``format: shake-table-table-model/1``, the fields of :class:`TableModel`,
    one mapping per effect; a field left out keeps its default).

    Raises
    ------
    TableModelError
        Naming the file and the field: a missing file, invalid YAML, an unknown field, a value outside its range.
    """
    path = Path(path)
    if not path.is_file():
        raise TableModelError(f'{path}: no such table model file')
    import yaml
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise TableModelError(f'{path}: not valid YAML: {err}') from err
    if not isinstance(data, dict) or data.get('format') != FORMAT:
        raise TableModelError(f'{path}: a table model file is a mapping with format: {FORMAT}')
    data = dict(data)
    del data['format']
    sections = {name: data.pop(name) for name in TableModel.EFFECTS if name in data}
    model = _section(path, '', TableModel, data)
    effects = {name: _section(path, name, type(getattr(model, name)), value) for name, value in sections.items()}
    model = replace(model, **effects)
    try:
        validate(model)
    except TableModelError as err:
        raise TableModelError(f'{path}: {err}') from err
    return model


def write_table_model(model: TableModel, path: str | Path) -> None:
    """Write ``model`` as a table model file that :func:`read_table_model` reads back to the same model."""
    import yaml
    Path(path).write_text(yaml.safe_dump(model.describe(), sort_keys=False))


def validate(model: TableModel, dt: float = 1e-3) -> None:
    """Raise TableModelError for a model that cannot run (beyond each field's range)."""
    if model.friction.static < model.friction.coulomb:
        raise TableModelError(f'friction.static ({model.friction.static:g} N) must be >= friction.coulomb '
                              f'({model.friction.coulomb:g} N)')
    cycle = model.displacement_sensor.cycle / dt
    if abs(cycle - round(cycle)) > 1e-9:
        raise TableModelError(f'displacement_sensor.cycle {model.displacement_sensor.cycle:g} s is not a whole '
                              f'number of {dt:g} s steps')
    try:
        delay_steps(model.delay, dt)
    except TableParameterError as err:
        raise TableModelError(f'delay: {err}') from err
    act = model.actuator
    if act.enabled and act.mode == 'current':
        # the current loop runs at the sub-step: stable and without ringing while K h / L <= 1
        h = dt / model.substeps
        ratio = act.current_loop_gain * h / act.inductance
        if ratio > 1.0:
            raise TableModelError(f'actuator.current_loop_gain {act.current_loop_gain:g} V/A is too fast for '
                                  f'substeps {model.substeps} (K h / L = {ratio:.2f} > 1): raise substeps or lower '
                                  'the gain')


# -- the core ----------------------------------------------------------------------------------------------------
def _second_order(fn_hz: float, zeta: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A unit-gain second-order low-pass, discretised by zero-order hold: (Ad, Bd, C) of x' = A x + B u, y = C x."""
    wn = 2.0 * math.pi * fn_hz
    a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])
    b = np.array([[0.0], [wn * wn]])
    ad, bd = zoh(a, b, dt)
    return ad, bd[:, 0], np.array([1.0, 0.0])


class PhysicalTable:
    """The physical table advanced one control period per :meth:`step` (module docstring).

    Parameters
    ----------
    model : TableModel
        The table and its effects.
    dt : float
        Control period [s].
    stroke : float
        Stroke limit [m]: a step ending beyond it raises :class:`~table_plant.errors.StrokeLimitError`.
    structure : Structure, optional
        A structure carried on the table (the mounted mode), coupled by partitioning as
        :class:`~table_plant.models.TablePlant` couples one: each step the table is advanced under the base shear
        of the step before, then the structure under the table's (true) motion.

    Notes
    -----
    State of the linear part, ``z = [y0, v0, (i), (q, q'), xc]``: the table's displacement and velocity, the coil
    current (actuator on), the table mode's coordinate (vibration on) and the inner controller's states. The
    actuator force is ``Kf i`` (on) or ``Kf G v_c`` (off: the ideal source of the amplifier's gain G),
    ``v_c = Cc xc + Dc (w - y0)`` the inner controller's
    output. Each sub-step holds the amplifier's output (voltage, or the ideal force) and the friction force.
    """

    def __init__(self, model: TableModel, dt: float = 0.001, stroke: float = 0.3,
                 structure: Structure | None = None) -> None:
        validate(model, dt)
        if not stroke > 0.0:
            raise TableModelError(f'stroke must be > 0 m, got {stroke}')
        self.model = model
        self.dt = dt
        self.stroke = stroke
        act = model.actuator
        m0 = model.mass
        wf = 2.0 * math.pi * INNER_ERROR_FILTER_HZ
        ac, bc, cc, dc = tf2ss(np.polymul(INNER_PID_NUM, [wf]), np.polymul(INNER_PID_DEN, [1.0, wf]))
        nc = ac.shape[0]
        self._cc, self._dc = cc[0].copy(), float(dc[0, 0])
        # indices of the linear state
        idx = {'y': 0, 'v': 1}
        n = 2
        if act.enabled:
            idx['i'] = n
            n += 1
        if model.vibration.enabled:
            idx['q'], idx['qd'] = n, n + 1
            n += 2
        idx['c'] = n
        n += nc
        self._idx = idx
        a = np.zeros((n, n))
        # inputs: [w (the inner loop's reference), F_ext (friction, on the mass), p (the held actuator input:
        # voltage with the actuator on, force without)]
        b = np.zeros((n, 3))
        y, v, c = idx['y'], idx['v'], idx['c']
        a[y, v] = 1.0
        a[v, y] = -model.suspension_stiffness / m0
        a[v, v] = -model.suspension_damping / m0
        b[v, 1] = 1.0 / m0
        if act.enabled:
            i = idx['i']
            a[v, i] = act.force_constant / m0
            a[i, i] = -act.resistance / act.inductance
            a[i, v] = -act.force_constant / act.inductance
            b[i, 2] = 1.0 / act.inductance
        else:
            b[v, 2] = 1.0 / m0
        if model.vibration.enabled:
            q, qd = idx['q'], idx['qd']
            wn = 2.0 * math.pi * model.vibration.frequency_hz
            a[q, qd] = 1.0
            a[qd, q] = -wn * wn
            a[qd, qd] = -2.0 * model.vibration.damping * wn
            gamma = model.vibration.participation / m0
            if act.enabled:
                a[qd, idx['i']] = gamma * act.force_constant
            else:
                b[qd, 2] = gamma
        # the inner controller: xc' = Ac xc + Bc (w - y0)
        a[c:, c:] = ac
        a[c:, y] = -bc[:, 0]
        b[c:, 0] = bc[:, 0]
        h = dt / model.substeps
        ad, bd = zoh(a, b, h)
        self._ad, self._bd = ad, bd
        self.z = np.zeros(n)
        self._nd = delay_steps(model.delay, dt)
        self._line: deque[float] = deque([0.0] * self._nd)
        # sensors
        rng = np.random.default_rng(model.seed)
        self._rng = rng
        acc = model.accelerometer
        self._acc_filter = _second_order(acc.bandwidth_hz, acc.damping, dt) if acc.enabled else None
        self._acc_x = np.zeros(2)
        ds = model.displacement_sensor
        self._cycle = round(ds.cycle / dt) if ds.enabled else 1
        self._held_displacement = 0.0
        conv = model.converter
        lat = conv.latency_steps if conv.enabled else 0
        self._latency: deque[tuple[float, float]] = deque([(0.0, 0.0)] * lat)
        path = model.controller_path
        self._controller_path = path.enabled and bool(path.acceleration_latency_steps or path.acceleration_lowpass_hz
                                                      or path.displacement_latency_steps)
        self._path_acc: deque[float] = deque([0.0] * path.acceleration_latency_steps)
        self._path_disp: deque[float] = deque([0.0] * path.displacement_latency_steps)
        # the first-order low-pass x' = wc (u - x) held over each step: x[k+1] = a x[k] + (1 - a) u[k]
        self._path_pole = math.exp(-2.0 * math.pi * path.acceleration_lowpass_hz * dt)
        self._path_x = 0.0
        dp = model.disturbance_path
        self._disturbance_line: deque[float] | None = (deque([0.0] * dp.latency_steps)
                                                       if dp.enabled and dp.latency_steps else None)
        self.step_index = 0
        #: diagnostics of the last step: the amplifier's output and the coil current (0 with the actuator off)
        self.last_voltage = 0.0
        self.last_current = 0.0
        self.saturated_steps = 0
        #: the carried structure, its latest response and its failure (as TablePlant's)
        self.carried = structure
        self.carried_response: StructureResponse | None = None
        self.carried_error: StructureRuntimeError | None = None
        self.structure = None                 # no structure in this plant's state space
        self._fd = 0.0

    @property
    def yielded_steps(self) -> int | None:
        """Steps in which the carried structure yielded (0 with nothing carried; None: its model does not tell)."""
        return self.carried.yielded_steps if self.carried is not None else 0

    def close(self) -> None:
        """Release a carried structure (an OpenSees model)."""
        if self.carried is not None:
            self.carried.close()

    def kernel_state(self) -> None:
        """No compiled step: the offline simulation runs a physical table in the Python loop."""
        return None

    # -- the parts evaluated at each sub-step's start ----------------------------------------------------------
    def _friction(self, v0: float) -> float:
        f = self.model.friction
        if not f.enabled:
            return 0.0
        level = f.coulomb + (f.static - f.coulomb) * math.exp(-(v0 / f.stribeck_velocity) ** 2)
        return -level * math.tanh(v0 / f.regularisation) - f.viscous * v0

    def _actuator_input(self, vc: float, i: float) -> tuple[float, bool]:
        """The held input of the actuator part for the inner controller's output ``vc`` and the coil current
        ``i`` at the sub-step's start, and whether a limit acted."""
        act = self.model.actuator
        if not act.enabled:                   # the ideal force source of the actuator's nominal gain
            return act.force_constant * act.amplifier_gain * vc, False
        if act.mode == 'current':
            target = act.amplifier_gain * vc
            limited = abs(target) > act.current_limit
            target = max(-act.current_limit, min(act.current_limit, target))
            voltage = act.current_loop_gain * (target - i)
        else:
            voltage = act.amplifier_gain * vc
            limited = False
            if abs(i) >= act.current_limit and voltage * i > 0.0:    # the amplifier folds back at its current limit
                voltage, limited = act.resistance * i, True
        if abs(voltage) > act.voltage_limit:
            voltage, limited = math.copysign(act.voltage_limit, voltage), True
        return voltage, limited

    # -- one step ------------------------------------------------------------------------------------------------
    def step(self, command: float, disturbance: float = 0.0) -> TableOutput:
        """Advance one period with ``command`` u and NDE ``disturbance`` u_d [m] entering the (delayed) loop.

        Raises
        ------
        StrokeLimitError
            The displacement at the end of the step is beyond ``stroke``.
        """
        model = self.model
        line = self._line
        if self._disturbance_line is not None:
            self._disturbance_line.append(disturbance)
            disturbance = self._disturbance_line.popleft()
        line.append(command + disturbance)
        w = line.popleft()
        idx = self._idx
        y, v, c = idx['y'], idx['v'], idx['c']
        z = self.z
        v_start = z[v]
        qd_start = z[idx['qd']] if model.vibration.enabled else 0.0
        cc, dc = self._cc, self._dc
        ad, bd = self._ad, self._bd
        limited_any = False
        u = np.zeros(3)
        u[0] = w
        i = idx.get('i')
        for _ in range(model.substeps):
            vc = float(cc @ z[c:]) + dc * (w - z[y])
            u[2], limited = self._actuator_input(vc, float(z[i]) if i is not None else 0.0)
            limited_any |= limited
            u[1] = self._friction(z[v]) + self._fd
            z = ad @ z + bd @ u
        self.z = z
        self.last_voltage = float(u[2]) if model.actuator.enabled else 0.0
        self.last_current = float(z[idx['i']]) if model.actuator.enabled else 0.0
        self.saturated_steps += limited_any
        k = self.step_index
        self.step_index = k + 1
        y0 = float(z[y])
        if not -self.stroke <= y0 <= self.stroke:
            raise StrokeLimitError(k, y0, self.stroke)
        rigid = float((z[v] - v_start) / self.dt)
        true_acc = rigid + ((z[idx['qd']] - qd_start) / self.dt if model.vibration.enabled else 0.0)
        fd = drift = fk = 0.0
        if self.carried is not None and self.carried_error is None:
            fd, drift, fk = step_carried(self, y0, float(z[v]), rigid)
        measured_acc, measured_disp = self._measure(k, true_acc, y0)
        out = TableOutput(displacement=measured_disp, acceleration=measured_acc, true_displacement=y0,
                          true_acceleration=rigid, velocity=float(z[v]), structure_force=fd, drift=drift,
                          restoring_force=fk)
        if self._controller_path:
            out.controller_acceleration, out.controller_displacement = self._controller_reading(measured_acc,
                                                                                                measured_disp)
        return out

    def _controller_reading(self, acceleration: float, displacement: float) -> tuple[float, float]:
        """The measurements through the controller's own path (:class:`ControllerPath`): the low-pass, then the
        latency."""
        path = self.model.controller_path
        if path.acceleration_lowpass_hz:
            pole = self._path_pole
            self._path_x = pole * self._path_x + (1.0 - pole) * acceleration
            acceleration = self._path_x
        if path.acceleration_latency_steps:
            self._path_acc.append(acceleration)
            acceleration = self._path_acc.popleft()
        if path.displacement_latency_steps:
            self._path_disp.append(displacement)
            displacement = self._path_disp.popleft()
        return acceleration, displacement

    def _measure(self, k: int, acceleration: float, displacement: float) -> tuple[float, float]:
        """What the controller reads of step ``k``'s acceleration (with the table mode) and displacement (the
        transducer measures at steps 0, cycle, 2 cycle, ... and holds in between)."""
        model = self.model
        acc = model.accelerometer
        if acc.enabled:
            ad, bd, cf = self._acc_filter
            self._acc_x = ad @ self._acc_x + bd * acceleration
            acceleration = acc.sensitivity * float(cf @ self._acc_x)
            if acc.noise_rms:
                acceleration += acc.noise_rms * float(self._rng.standard_normal())
            if acc.hum_rms:
                acceleration += acc.hum_rms * math.sqrt(2.0) * math.sin(2.0 * math.pi * acc.hum_hz * k * self.dt)
        ds = model.displacement_sensor
        if ds.enabled:
            if k % self._cycle == 0:
                d = displacement + (ds.noise_rms * float(self._rng.standard_normal()) if ds.noise_rms else 0.0)
                self._held_displacement = _quantise(d, ds.resolution)
            displacement = self._held_displacement
        conv = model.converter
        if conv.enabled:
            acceleration = _quantise(acceleration, conv.acceleration_resolution)
            displacement = _quantise(displacement, conv.displacement_resolution)
            if conv.latency_steps:
                self._latency.append((acceleration, displacement))
                acceleration, displacement = self._latency.popleft()
        return acceleration, displacement


def _quantise(value: float, step: float) -> float:
    return step * round(value / step) if step > 0.0 else value
