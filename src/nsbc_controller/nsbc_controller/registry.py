"""Table controllers by name: the built-ins, the installed plug-ins, and files defining ``make_controller``.

``--controller`` takes one of three things (docs/controllers.md):

- a built-in, ``ibc`` or ``nsbc``: :class:`~nsbc_controller.controller.SignalBasedController`, which the compiled
  offline loop also runs;
- the name of a controller an installed Python package registers under the entry-point group
  :data:`ENTRY_POINT_GROUP` (as pluginlib does for ros2_control), the entry point being its ``make_controller``::

      [project.entry-points."shake_table.controllers"]
      my_controller = "my_package.controller:make_controller"

- a ``.py`` file that defines ``make_controller(context)``;
- ``external``: no controller node is started; a node of the user's, in any language, answers on the command
  topic (the protocol: docs/controllers.md "An external controller node").

Importable without numpy (the command line's ``--help`` lists the names).
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
from collections.abc import Callable, Mapping
from importlib.metadata import entry_points
from pathlib import Path

from nsbc_controller.errors import ControllerLoadError
from nsbc_controller.settings import CONTROLLERS

#: The entry-point group an installed package registers its controllers under.
ENTRY_POINT_GROUP = 'shake_table.controllers'
#: What a controller file must define.
FACTORY = 'make_controller'
#: ``--controller external``: the run waits for a node of the user's to answer.
EXTERNAL = 'external'


def is_builtin(spec: str) -> bool:
    """Whether ``spec`` names a built-in controller (``ibc``, ``nsbc``)."""
    return spec in CONTROLLERS


def is_external(spec: str) -> bool:
    """Whether ``spec`` asks for an external controller node (``--controller external``)."""
    return spec == EXTERNAL


def is_file(spec: str) -> bool:
    """Whether ``spec`` is a controller file (a ``.py`` path) rather than a name."""
    return spec.endswith('.py')


def label(spec: str) -> str:
    """A controller's short name, for case ids, tables and titles: a file's stem, else the name."""
    return Path(spec).stem if is_file(spec) else spec


def display_name(spec: str) -> str:
    """A controller as a summary, a table or a figure names it: IBC, NSBC, or a plug-in's name or file stem
    (``my_controller``, never the path upper-cased)."""
    return spec.upper() if is_builtin(spec) else label(spec)


def answering_name(spec: str, node: str = 'nsbc_controller') -> str:
    """How the run's messages name the controller that answers the table (the watchdog, a failure, the peers):
    ``controller my_controller.py`` for a file, ``controller NAME`` for an entry point, the node ``node`` for a
    built-in. An external node is named by its own name once the plant sees it (``controller /external_pd``)."""
    if is_builtin(spec):
        return node
    if is_file(spec):
        return f'controller {Path(spec).name}'
    return f'controller {spec}' if not is_external(spec) else 'controller (external node)'


def installed() -> dict[str, str]:
    """The controllers installed packages register (:data:`ENTRY_POINT_GROUP`): name -> ``module:attribute``."""
    return {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)}


def names() -> list[str]:
    """Every controller name ``--controller`` takes: the built-ins and the installed ones."""
    return list(CONTROLLERS) + sorted(set(installed()) - set(CONTROLLERS) - {EXTERNAL}) + [EXTERNAL]


def check(spec: str) -> None:
    """ControllerLoadError unless ``spec`` is a built-in, an installed name or an existing ``.py`` file."""
    if not isinstance(spec, str) or not spec:
        raise ControllerLoadError(f'controller must be a name ({", ".join(names())}) or a .py file, got {spec!r}')
    if is_builtin(spec) or is_external(spec):
        return
    if is_file(spec):
        if not Path(spec).is_file():
            raise ControllerLoadError(f'controller file {spec} not found')
        return
    if spec not in installed():
        raise ControllerLoadError(f'controller {spec!r} is not known: the names are {", ".join(names())} '
                                  f'(installed packages add theirs under the entry-point group {ENTRY_POINT_GROUP}), '
                                  'or give a .py file defining make_controller(context)')


def _load_file(path: Path) -> Callable:
    if not path.is_file():
        raise ControllerLoadError(f'controller file {path} not found')
    resolved = path.resolve()
    # a module name of its own per file (two files may share a name), registered so that dataclasses and
    # pickling inside the file find their module
    name = f'shake_table_controller_{resolved.stem}_{hashlib.sha1(str(resolved).encode()).hexdigest()[:8]}'
    spec = importlib.util.spec_from_file_location(name, resolved)
    if spec is None or spec.loader is None:
        raise ControllerLoadError(f'controller file {path}: not a Python file')
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as err:
        del sys.modules[name]
        raise ControllerLoadError(f'controller file {path} raised on import: {type(err).__name__}: {err}') from err
    factory = getattr(module, FACTORY, None)
    if not callable(factory):
        raise ControllerLoadError(f'controller file {path} defines no {FACTORY}(context) function')
    return factory


def factory(spec: str) -> Callable:
    """The ``make_controller`` of a controller file or an installed name (not of a built-in)."""
    if is_builtin(spec) or is_external(spec):
        raise ControllerLoadError(f'{spec} is not a plug-in: the experiment builds it (or, external, a node of '
                                  'the user\'s answers)')
    if is_file(spec):
        return _load_file(Path(spec))
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == spec:
            try:
                made = ep.load()
            except Exception as err:
                raise ControllerLoadError(f'controller {spec!r} ({ep.value}) cannot be loaded: '
                                          f'{type(err).__name__}: {err}') from err
            if not callable(made):
                raise ControllerLoadError(f'controller {spec!r} ({ep.value}) is not a make_controller function')
            return made
    check(spec)                  # raises, naming the known names
    raise ControllerLoadError(f'controller {spec!r} is not known')


def make(spec: str, context: object) -> object:
    """The controller of ``spec`` made for ``context`` (its ``make_controller(context)``), behind the step
    interface (:class:`~nsbc_controller.contract.ContractController`)."""
    from nsbc_controller.contract import ContractController
    make_controller = factory(spec)
    try:
        controller = make_controller(context)
    except Exception as err:
        raise ControllerLoadError(f'controller {spec}: make_controller raised {type(err).__name__}: {err}') from err
    if controller is None:
        raise ControllerLoadError(f'controller {spec}: make_controller returned None')
    return ContractController(controller, context, spec)


def parse_params(pairs: list[str], files: list[str] | None = None) -> dict[str, object]:
    """``--controller-params FILE.yaml`` (each a mapping, in order) then ``--controller-param NAME=VALUE`` (values
    as YAML scalars: ``0.5`` a float, ``true`` a bool, ``abc`` a string), the later ones winning."""
    import yaml
    params: dict[str, object] = {}
    for file in files or []:
        try:
            loaded = yaml.safe_load(Path(file).read_text())
        except (OSError, yaml.YAMLError) as err:
            raise ControllerLoadError(f'--controller-params {file}: cannot read it: {err}') from err
        if loaded is None:
            continue
        if not isinstance(loaded, Mapping) or not all(isinstance(k, str) for k in loaded):
            raise ControllerLoadError(f'--controller-params {file}: expected a mapping of names to values')
        params.update(loaded)
    for pair in pairs:
        name, sep, value = pair.partition('=')
        if not sep or not name.strip():
            raise ControllerLoadError(f'--controller-param {pair!r}: expected NAME=VALUE')
        try:
            parsed = yaml.safe_load(value) if value.strip() else ''
        except yaml.YAMLError as err:
            raise ControllerLoadError(f'--controller-param {pair!r}: the value is not a YAML scalar: {err}') from err
        if isinstance(parsed, (dict, list)):
            raise ControllerLoadError(f'--controller-param {pair!r}: the value must be a scalar (number, bool, '
                                      'string); give a structure in --controller-params FILE.yaml')
        params[name.strip()] = parsed
    return params
