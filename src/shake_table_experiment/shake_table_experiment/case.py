"""One experiment case: what is shaken, by which controller, on which table, with which reference.

A case is the single description shared by the offline simulation, the ROS graph and the campaigns, so the same
case gives the same physics wherever it runs.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from ground_motion.records import WINDOW_TAPER_S, GroundMotion
from ground_motion.reference import ReferenceSpec
from nsbc_controller import registry
from nsbc_controller.contract import ControllerContext, ControllerModel, make_context
from nsbc_controller.errors import ControllerLoadError
from nsbc_controller.linear_model import DiscreteAccelerationModel, PhysicalModel, first_mode_model
from nsbc_controller.settings import ControllerSettings
from numerical_structure.model_file import StructureDefinition, read_structure_model
from numerical_structure.sdof import StructureParameters
from shake_table_experiment.choices import DT, MODE_HELP, MODES, STRUCTURES
from shake_table_experiment.errors import CaseError
from shake_table_paper.values import VELOCITY_SWITCHING_HZ
from table_plant.models import TableParameters
from table_plant.noise import PAPER_NOISE, SensorNoise
from table_plant.physical import TableModel
from table_plant.safety import SafetySettings



@dataclass(frozen=True)
class Case:
    """Everything that decides a run.

    ``mode``: ``mounted`` = the structure is part of the plant (numerical simulation, Eq. 3; actual-structure
    case); ``nde`` = bare table disturbed by a numerical structure through ``u_d = f_d / k0b`` (Eq. 5).
    """

    record: str | None = None              # path; None = built-in synthetic motion
    units: str | None = None               # g | gal | m/s2; None = the format's default
    amplitude: float = 1.0
    window: tuple[float, float] | None = None
    structure: str = 'nonlinear'
    controller: str = 'nsbc'               # ibc | nsbc | an installed controller's name | a .py file (registry)
    mode: str = 'mounted'
    noise: SensorNoise | None = PAPER_NOISE
    table: TableParameters = field(default_factory=TableParameters)
    structure_params: StructureParameters = field(default_factory=StructureParameters)
    model: PhysicalModel | None = None     # None = the initial parameters exactly known (paper Section 3.1)
    model_tf: tuple[tuple[float, ...], tuple[float, ...]] | None = None   # identified G0d(s) (num, den)
    settings: ControllerSettings = field(default_factory=ControllerSettings)
    playback: str | None = None            # .npy of commands played open loop (identification) instead of a controller
    velocity_switching_hz: float = VELOCITY_SWITCHING_HZ
    stroke: float = 0.3
    substeps: int = 10
    safety: SafetySettings = field(default_factory=SafetySettings)   # the plant's interlocks (graph runs)
    structure_file: str | None = None      # a shear_building YAML or an OpenSeesPy .py (with_structure_model)
    storey_every: int = 10                 # a structure file's StoreyResponse every this many steps (0 = none)
    #: the ``params`` of a controller of the contract (``--controller-param``), as sorted (name, value) pairs
    controller_params: tuple[tuple[str, object], ...] = ()
    #: a physical table (``--table-model FILE``, table_plant.physical) instead of ``table``'s equivalent loop; its
    #: sensors replace ``noise``. ``table`` stays the controller's and the NDE's table (Eq. 16: k0b, the model)
    table_model: TableModel | None = None
    #: a window's taper and its zones to and from rest [s] (ground_motion.records.prepare_reference); 0 = the plain cut
    window_taper: float = WINDOW_TAPER_S

    def __post_init__(self) -> None:
        # One value per fact: the controller kind and the structure's linearity are ``controller`` and
        # ``structure``; the nested settings carry the same values, never others.
        if isinstance(self.settings, ControllerSettings) and self.settings.kind != self.controller:
            object.__setattr__(self, 'settings', replace(self.settings, kind=self.controller))
        if isinstance(self.controller_params, dict):
            object.__setattr__(self, 'controller_params', tuple(sorted(self.controller_params.items())))
        nonlinear = self.structure == 'nonlinear'
        if isinstance(self.structure_params, StructureParameters) and self.structure_params.nonlinear != nonlinear:
            object.__setattr__(self, 'structure_params', replace(self.structure_params, nonlinear=nonlinear))

    def validate(self) -> None:
        """Raise CaseError naming the option and its allowed values."""
        if self.structure not in STRUCTURES:
            raise CaseError(f'structure must be one of {STRUCTURES}, got {self.structure!r}')
        try:
            registry.check(self.controller)
        except ControllerLoadError as err:
            raise CaseError(str(err)) from err
        if self.controller_params and registry.is_builtin(self.controller):
            raise CaseError(f'--controller-param is for a controller of the contract; {self.controller} takes its '
                            'settings as options: --feedback-gain G (the NSBC feedback), --model MODEL.yaml (its '
                            'model, from shake-table sysid)')
        if self.mode not in MODES:
            raise CaseError(f'mode must be one of {MODES}, got {self.mode!r}')
        if not 0.0 < self.amplitude <= 10.0:
            raise CaseError(f'amplitude must be in (0, 10] (1.0 = 100 %), got {self.amplitude}')
        if not 0.0 <= self.window_taper <= 10.0:
            raise CaseError(f'--window-taper must be in [0, 10] s (0 = the plain cut), got {self.window_taper}')
        if self.substeps < 1:
            raise CaseError(f'substeps must be >= 1, got {self.substeps}')
        if self.table_model is not None and self.noise is not None:
            raise CaseError('a case with a table model has the noise of its sensors: give noise None (the model '
                            "file's accelerometer, displacement_sensor and converter)")
        if self.storey_every < 0:
            raise CaseError(f'storey_every must be >= 0 (0 = no storey response), got {self.storey_every}')

    @property
    def structure_model(self) -> StructureParameters:
        """The structure as simulated (linear or Eq. 11): ``structure_params``, whose ``nonlinear`` is
        ``structure``'s (``__post_init__``)."""
        return self.structure_params

    @property
    def controller_settings(self) -> ControllerSettings:
        """Controller settings: ``settings``, whose ``kind`` is the case's ``controller`` (``__post_init__``)."""
        return self.settings

    @property
    def controller_model(self) -> PhysicalModel:
        """The physical parameters of the controller's Eq. 13 model: ``model``, or the plant's initial parameters
        exactly known (paper Section 3.1); for a ``structure_file``, the table carrying the first mode of the
        structure's linearisation (:func:`~nsbc_controller.linear_model.first_mode_model`)."""
        if self.model is not None:
            return self.model
        s, t = self.structure_params, self.table
        if self.structure_file is not None:
            return _first_mode(self.structure_file, t.m0, t.c0, t.k0)
        return PhysicalModel(m0=t.m0, c0=t.c0, k0=t.k0, m1=s.m1, c1=s.c1, k1=s.k1)

    def structure_definition(self) -> StructureDefinition | None:
        """The structure of ``structure_file`` (read once per file and modification time), or None."""
        if self.structure_file is None:
            return None
        return _definition(self.structure_file)

    def linear_model(self) -> DiscreteAccelerationModel:
        """The controller's linear model: identified TF if given, else Eq. 13 from :attr:`controller_model`."""
        if self.model_tf is not None:
            return DiscreteAccelerationModel(self.model_tf[0], self.model_tf[1], DT)
        return DiscreteAccelerationModel.from_physical(self.controller_model, DT)

    def controller_context(self, reference: np.ndarray) -> ControllerContext:
        """What a controller of the contract is made with for ``reference`` (docs/controllers.md)."""
        lin = self.linear_model()             # G0d(s) as the built-ins use it (normalised: den[0] = 1)
        model = ControllerModel(numerator=tuple(float(v) for v in lin.num_s),
                                denominator=tuple(float(v) for v in lin.den_s), delay_s=self.settings.model_delay)
        return make_context(reference, DT, model, self.mode, dict(self.controller_params),
                            self.settings.highpass_hz)

    def reference_spec(self) -> ReferenceSpec:
        """What the reference is made of: the one definition the offline simulation and every node build it from
        (``ground_motion.reference``)."""
        return ReferenceSpec(self.record or '', self.units or '', float(self.amplitude),
                             tuple(self.window) if self.window else None, DT, float(self.window_taper))

    def ground_motion(self) -> GroundMotion:
        """The reference record as read (before resampling/scaling/windowing)."""
        return self.reference_spec().motion()

    def reference(self) -> GroundMotion:
        """Reference acceleration at 1 kHz, scaled and windowed (zeros as long as a played-back command)."""
        if self.playback is not None:
            n = np.load(self.playback).size
            return GroundMotion(np.zeros(n), DT, 'playback', self.playback)
        return self.reference_spec().prepare()

    def describe(self) -> dict:
        """JSON-ready settings of the case, as run: the controller settings and the structure with the case's
        controller and structure kind."""
        d = asdict(self)
        d['window'] = list(self.window) if self.window else None
        d['record'] = self.record or 'built-in synthetic'
        d['settings'] = asdict(self.controller_settings)
        d['structure_params'] = asdict(self.structure_model)
        d['mode_meaning'] = MODE_HELP[self.mode] if self.mode in MODE_HELP else ''
        definition = self.structure_definition()
        if definition is not None:
            d['structure'] = definition.kind
            d['structure_model'] = definition.describe()
            d['structure_params'] = None
        return d


def with_structure_model(case: Case, path: str | Path) -> Case:
    """``case`` with the structure of a model file: a ``kind: sdof`` file sets the paper's SDOF parameters (so every
    path, the mounted mode included, runs it as ``--structure``), any other kind becomes ``structure_file``."""
    definition = _definition(str(path))
    if definition.kind == 'sdof':
        return replace(case, structure='nonlinear' if definition.sdof.nonlinear else 'linear',
                       structure_params=definition.sdof)
    return replace(case, structure_file=str(path))


@lru_cache(maxsize=16)
def _read(path: str, mtime: float) -> StructureDefinition:
    return read_structure_model(path)


def _definition(path: str) -> StructureDefinition:
    p = Path(path)
    return _read(str(p.resolve()) if p.exists() else path, p.stat().st_mtime if p.exists() else 0.0)


@lru_cache(maxsize=16)
def _first_mode_cached(path: str, mtime: float, m0: float, c0: float, k0: float) -> PhysicalModel:
    return first_mode_model(m0, c0, k0, *_read(path, mtime).linearization())


def _first_mode(path: str, m0: float, c0: float, k0: float) -> PhysicalModel:
    p = Path(path)
    return _first_mode_cached(str(p.resolve()), p.stat().st_mtime, m0, c0, k0)


def on_actual_table(case: Case) -> Case:
    """``case`` on the table carrying the steel structure of paper Section 4.2 (the Eq. 17 parameters), its
    structure keeping the case's Eq. 11 spring."""
    from table_plant.models import ACTUAL_STRUCTURE, ACTUAL_TABLE
    return replace(case, table=ACTUAL_TABLE,
                   structure_params=replace(ACTUAL_STRUCTURE, trilinear=case.structure_params.trilinear))


#: The format tag of a case file (``case.json``: a campaign writes one beside each case's result). Version 2 has
#: one value per fact (``settings.kind`` is ``controller``, ``structure_params.nonlinear`` is ``structure``); a
#: version-1 file, whose nested values were the defaults whatever the case, is read by its top-level values.
CASE_FORMAT = 'shake-table-case/2'
_CASE_FORMATS = ('shake-table-case/1', CASE_FORMAT)


def case_to_json(case: Case) -> dict:
    """``case`` as a JSON-ready document that :func:`read_case` turns back into the same case, to the last bit
    (floats are written as Python's shortest repr, which reads back exactly)."""
    return {'format': CASE_FORMAT, 'case': asdict(case)}


def read_case(path: str | Path) -> Case:
    """The case of a ``case.json`` (:func:`case_to_json`), validated; CaseError names the file and the field."""
    import json
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except (OSError, ValueError) as err:
        raise CaseError(f'{p}: cannot read the case file: {err}') from err
    if not isinstance(doc, dict) or doc.get('format') not in _CASE_FORMATS or not isinstance(doc.get('case'), dict):
        raise CaseError(f'{p}: not a case file (expected {{"format": "{CASE_FORMAT}", "case": {{...}}}}, as a '
                        'campaign writes in cases/<id>/case.json)')
    try:
        if doc['format'] == CASE_FORMAT:
            _refuse_contradictions(doc['case'])
        case = _from_json(Case, doc['case'], 'case')
        case.validate()
    except CaseError as err:
        raise CaseError(f'{p}: {err}') from err
    return case


def _refuse_contradictions(doc: dict) -> None:
    """CaseError when a case document says one fact twice with two values."""
    settings, structure = doc.get('settings'), doc.get('structure_params')
    if isinstance(settings, dict) and 'kind' in settings and 'controller' in doc \
            and settings['kind'] != doc['controller']:
        raise CaseError(f'case.settings.kind {settings["kind"]!r} contradicts case.controller '
                        f'{doc["controller"]!r}: give one value')
    if isinstance(structure, dict) and 'nonlinear' in structure and 'structure' in doc \
            and bool(structure['nonlinear']) != (doc['structure'] == 'nonlinear'):
        raise CaseError(f'case.structure_params.nonlinear {structure["nonlinear"]!r} contradicts case.structure '
                        f'{doc["structure"]!r}: give one value')


def _from_json(cls: type, value: object, where: str):
    """An instance of the dataclass ``cls`` from its ``asdict`` form (nested dataclasses, tuples, dicts)."""
    import typing
    from dataclasses import fields, is_dataclass
    if not isinstance(value, dict):
        raise CaseError(f'{where}: expected a mapping, got {type(value).__name__}')
    hints = typing.get_type_hints(cls)
    names = {f.name for f in fields(cls)}
    unknown = set(value) - names
    if unknown:
        raise CaseError(f'{where}: unknown field(s) {sorted(unknown)}; allowed: {sorted(names)}')

    def convert(tp, v, at: str):
        if v is None:
            return None
        origin, args = typing.get_origin(tp), typing.get_args(tp)
        if origin in (typing.Union, __import__('types').UnionType):
            return convert(next(a for a in args if a is not type(None)), v, at)
        if is_dataclass(tp):
            return _from_json(tp, v, at)
        if origin is tuple:
            if not isinstance(v, (list, tuple)):
                raise CaseError(f'{at}: expected a list, got {v!r}')
            kinds = [args[0]] * len(v) if len(args) == 2 and args[1] is Ellipsis else list(args)
            if len(kinds) != len(v):
                raise CaseError(f'{at}: expected {len(kinds)} values, got {len(v)}')
            return tuple(convert(k, x, f'{at}[{i}]') for i, (k, x) in enumerate(zip(kinds, v)))
        if origin is dict:
            return {key: convert(args[1], x, f'{at}.{key}') for key, x in v.items()}
        if tp is float:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise CaseError(f'{at}: expected a number, got {v!r}')
            return float(v)
        return v
    return cls(**{name: convert(hints[name], v, f'{where}.{name}') for name, v in value.items()})
