"""Structure model files: ``--structure-model FILE`` and the node parameter ``structure_model``.

- ``.yaml``/``.yml``: a built-in kind, ``kind: sdof`` (the paper's SDOF: ``m1``, ``c1``, ``k1``, ``spring: linear
  | trilinear`` and the Eq. 11 ``delta11``, ``delta12``, ``r11``, ``r12``) or ``kind: shear_building`` (``storeys``:
  a list, bottom up, of ``mass``, ``stiffness``, ``law`` and the law's parameters, ``damping`` per storey; the
  building's ``damping: storey | rayleigh`` and ``rayleigh: {modes: [i, j], ratios: [zi, zj]}``).
- ``.py``: an OpenSeesPy model, ``build_model(ops)`` (:mod:`numerical_structure.opensees_model`).

``docs/structures.md`` is the tutorial; ``examples/structures/`` has one file of each kind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from numerical_structure.errors import StructureModelError, StructureParameterError
from numerical_structure.sdof import SDOFStructure, StructureParameters
from numerical_structure.shear_building import LAWS, ShearBuilding, ShearBuildingParameters, Storey
from numerical_structure.structure import Structure

KINDS = ('sdof', 'shear_building', 'opensees')
_SDOF_KEYS = ('kind', 'm1', 'c1', 'k1', 'spring', 'delta11', 'delta12', 'r11', 'r12', 'description')
_BUILDING_KEYS = ('kind', 'storeys', 'damping', 'rayleigh', 'description')
_STOREY_KEYS = tuple(f.name for f in fields(Storey))


@dataclass(frozen=True)
class StructureDefinition:
    """A structure model read from a file: what to build, and its linear model for the controller.

    Attributes
    ----------
    path : str
        The file.
    kind : str
        ``sdof``, ``shear_building`` or ``opensees``.
    sdof : StructureParameters or None
        The paper's SDOF of a ``kind: sdof`` file (``nonlinear`` for ``spring: trilinear``).
    building : ShearBuildingParameters or None
        The building of a ``kind: shear_building`` file.
    """

    path: str
    kind: str
    sdof: StructureParameters | None = None
    building: ShearBuildingParameters | None = None

    def build(self, dt: float, substeps: int = 10) -> Structure:
        """A fresh structure to step (an OpenSees model: the one of this process)."""
        if self.kind == 'sdof':
            return SDOFStructure(self.sdof, dt, substeps=substeps)
        if self.kind == 'shear_building':
            return ShearBuilding(self.building, dt, substeps=substeps)
        from numerical_structure.opensees_model import OpenSeesStructure
        return OpenSeesStructure(self.path, dt)

    @property
    def storeys(self) -> int:
        """Number of storeys (an OpenSees model: its floor nodes, read when it is built)."""
        if self.kind == 'sdof':
            return 1
        if self.kind == 'shear_building':
            return self.building.n
        return 0

    def linearization(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``M``, ``C``, ``K`` over ``[y0, DOFs]`` with the initial stiffness (the controller's Eq. 13 model)."""
        if self.kind == 'sdof':
            s = self.sdof
            one = ShearBuildingParameters((Storey(s.m1, s.k1, damping=s.c1),))
            return one.linearization()
        if self.kind == 'shear_building':
            return self.building.linearization()
        from numerical_structure.opensees_model import OpenSeesStructure
        model = OpenSeesStructure(self.path, 0.001)
        try:
            return model.linearization()
        finally:
            model.close()

    def describe(self) -> dict:
        """JSON-ready description (the file, its kind and what it holds)."""
        out: dict[str, Any] = {'path': self.path, 'kind': self.kind}
        if self.sdof is not None:
            out['mass'] = self.sdof.m1
            out['natural_frequency_hz'] = self.sdof.natural_frequency_hz
        if self.building is not None:
            f, _ = self.building.modes()
            out['storeys'] = self.building.n
            out['mass'] = self.building.mass
            out['natural_frequencies_hz'] = [float(v) for v in f]
            out['modal_damping_ratios'] = [float(v) for v in self.building.modal_damping_ratios()]
        return out


def _number(path: Path, where: str, value: Any) -> float:
    if isinstance(value, str):
        # PyYAML follows YAML 1.1, where 1.0e5 (no sign in the exponent) is a string, not a float
        try:
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise StructureModelError(f'{path}: {where} must be a finite number, got {value!r}')
    return float(value)


def _only(path: Path, where: str, data: dict, allowed: tuple[str, ...]) -> None:
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise StructureModelError(f'{path}: {where}unknown field(s) {", ".join(unknown)}; allowed: '
                                  f'{", ".join(allowed)}')


def _sdof(path: Path, data: dict) -> StructureDefinition:
    _only(path, '', data, _SDOF_KEYS)
    spring = data.get('spring', 'linear')
    if spring not in ('linear', 'trilinear'):
        raise StructureModelError(f"{path}: spring must be 'linear' or 'trilinear' (paper Eq. 11), got {spring!r}")
    base = StructureParameters()
    values = {k: _number(path, k, data[k]) for k in ('m1', 'c1', 'k1') if k in data}
    tri = {k: _number(path, k, data[k]) for k in ('delta11', 'delta12', 'r11', 'r12') if k in data}
    params = replace(base, **values, nonlinear=spring == 'trilinear', trilinear=replace(base.trilinear, **tri))
    try:
        params.validate()
        if spring == 'linear' and tri:
            raise StructureParameterError(f'{", ".join(tri)} need spring: trilinear')
    except StructureParameterError as err:
        raise StructureModelError(f'{path}: {err}') from err
    return StructureDefinition(str(path), 'sdof', sdof=params)


def _building(path: Path, data: dict) -> StructureDefinition:
    _only(path, '', data, _BUILDING_KEYS)
    storeys = data.get('storeys')
    if not isinstance(storeys, list) or not storeys:
        raise StructureModelError(f'{path}: storeys must be a non-empty list (bottom up) of storeys with mass, '
                                  f'stiffness and law')
    built = []
    for i, item in enumerate(storeys, 1):
        where = f'storeys[{i}] '
        if not isinstance(item, dict):
            raise StructureModelError(f'{path}: {where}must be a mapping, got {item!r}')
        _only(path, where, item, _STOREY_KEYS)
        for key in ('mass', 'stiffness'):
            if key not in item:
                raise StructureModelError(f'{path}: {where}has no {key}')
        law = item.get('law', 'linear')
        if law not in LAWS:
            raise StructureModelError(f'{path}: {where}law must be one of {", ".join(LAWS)}, got {law!r}')
        values = {k: _number(path, where + k, v) for k, v in item.items() if k != 'law'}
        if law in ('bilinear', 'bouc_wen') and 'yield_drift' not in values:
            raise StructureModelError(f'{path}: {where}law {law} needs yield_drift [m] > 0')
        built.append(Storey(law=law, **values))
    damping = data.get('damping', 'storey')
    rayleigh = data.get('rayleigh') or {}
    if not isinstance(rayleigh, dict):
        raise StructureModelError(f'{path}: rayleigh must be a mapping with modes and ratios')
    _only(path, 'rayleigh: ', rayleigh, ('modes', 'ratios'))
    kwargs: dict[str, Any] = {}
    if 'modes' in rayleigh:
        kwargs['rayleigh_modes'] = tuple(int(v) for v in rayleigh['modes'])
    if 'ratios' in rayleigh:
        kwargs['rayleigh_ratios'] = tuple(_number(path, 'rayleigh ratios', v) for v in rayleigh['ratios'])
    for key in ('rayleigh_modes', 'rayleigh_ratios'):
        if key in kwargs and len(kwargs[key]) != 2:
            raise StructureModelError(f'{path}: rayleigh {key.split("_")[1]} must be two values')
    params = ShearBuildingParameters(tuple(built), damping=damping, **kwargs)
    try:
        params.validate()
    except StructureParameterError as err:
        raise StructureModelError(f'{path}: {err}') from err
    return StructureDefinition(str(path), 'shear_building', building=params)


def read_structure_model(path: str | Path) -> StructureDefinition:
    """Read a structure model file (module docstring).

    Raises
    ------
    StructureModelError
        Naming the file and the field: a missing file, an unknown suffix or kind, a missing or unknown field, a
        value outside its range. An OpenSees file is checked when it is built (it runs the user's code).
    """
    path = Path(path)
    if not path.is_file():
        raise StructureModelError(f'{path}: no such structure model file')
    if path.suffix == '.py':
        return StructureDefinition(str(path), 'opensees')
    if path.suffix not in ('.yaml', '.yml'):
        raise StructureModelError(f'{path}: a structure model is a .yaml file (built-in kinds: sdof, '
                                  f'shear_building) or a .py OpenSeesPy file, not {path.suffix or "no suffix"}')
    import yaml                     # here: a structure file's, not every command's start (15 ms)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise StructureModelError(f'{path}: not valid YAML: {err}') from err
    if not isinstance(data, dict):
        raise StructureModelError(f'{path}: expected a mapping with a kind (sdof or shear_building)')
    kind = data.get('kind')
    if kind == 'sdof':
        return _sdof(path, data)
    if kind == 'shear_building':
        return _building(path, data)
    raise StructureModelError(f'{path}: kind must be sdof or shear_building (an OpenSeesPy model is a .py file), '
                              f'got {kind!r}')
