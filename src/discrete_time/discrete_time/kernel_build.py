"""How a package builds the compiled kernels beside its cores.

Used by the ``setup.py`` of ``numerical_structure``, ``nsbc_controller``, ``table_plant`` and of the offline loop:
one set of compiler flags, and where the headers of the packages a kernel includes are (each header is included
by its package's name, ``"numerical_structure/integrator_kernel.h"``, ``"discrete_time/kernel_io.h"``). No
setuptools import here: a ``setup.py`` makes its ``Extension`` with these.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

#: No fused multiply-add (it rounds once where Python rounds twice) and no fast-math: the kernels' numbers are the
#: cores' to the last bit.
COMPILE_ARGS = ['-O2', '-ffp-contract=off', '-fno-fast-math', '-std=c99']


def extension_args(here: str | Path, *packages: str) -> dict:
    """The ``Extension`` keywords of a kernel built in ``here`` (a package's source, beside its ``setup.py``) that
    includes the headers of ``packages``: the include directories, every header as a dependency (a changed header
    of another package rebuilds the kernel) and :data:`COMPILE_ARGS`.

    Each package is where Python finds it (installed, or its source in a develop workspace), else its source
    beside ``here`` in ``src/`` (a build outside colcon).
    """
    dirs = include_dirs(here, *packages)
    own = Path(here).resolve().name
    headers = sorted(str(h) for d, name in zip(dirs, (own,) + packages) for h in (Path(d) / name).glob('*.h'))
    return {'include_dirs': dirs, 'depends': headers, 'extra_compile_args': list(COMPILE_ARGS)}


def include_dirs(here: str | Path, *packages: str) -> list[str]:
    """The include directories of a kernel built in ``here`` that includes the headers of ``packages``
    (:func:`extension_args`)."""
    here = Path(here).resolve()
    dirs = [str(here)]
    for package in packages:
        spec = importlib.util.find_spec(package)
        if spec is not None and spec.submodule_search_locations:
            found = Path(next(iter(spec.submodule_search_locations))).parent
        else:
            found = here.parent / package
        if not (found / package).is_dir():
            raise FileNotFoundError(f'the headers of {package} are not at {found / package}: build {package} first')
        dirs.append(str(found))
    return dirs
