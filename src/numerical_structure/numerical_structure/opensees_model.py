"""An OpenSeesPy model as the numerical structure, one ``analyze(1, dt)`` per control period.

The user's file defines ``build_model(ops)``: it builds the model with the given ``openseespy.opensees`` module
(nodes, masses, elements, materials, damping; the base node(s) fixed in the excitation direction) and returns a
dict with ``base_nodes`` (node tags whose reactions sum to the base shear), ``dof`` (the excitation DOF, 1-based)
and optionally ``floor_nodes`` (bottom up, for the storey-by-storey response). This module adds the rest:

- **the excitation**: the base nodes' fixes in ``dof`` are replaced by an imposed displacement (a single-point
  constraint in a load pattern of its own). OpenSees has no command to change an imposed value between steps
  (removing and re-adding the constraint every step works, but slows down linearly with the steps taken: 110 us
  a step after 5000 steps, 725 us after 20000), so the constraint's value is the pattern's factor under a
  ``Linear`` time series, and the domain's pseudo-time is set before each step to end it at the measured table
  displacement (4 us a step, constant). The model's own load patterns must therefore be constant (gravity made
  constant by ``loadConst``), which is checked. The base nodes' velocity at the start of the step is set to the
  Eq. 6 velocity, so the Newmark velocity of the imposed motion is that of the table, not a trapezoidal
  differentiation of the noisy displacement (40x smaller error in the base shear of the paper's SDOF).
- **the analysis**: ``Transformation`` constraints (the ``Plain`` handler silently ignores an imposed support
  displacement), Newmark average acceleration, Newton with a displacement-increment test.
- **the base shear**: ``-sum`` of the base nodes' reactions from ``reactions('-dynamic')``, which includes the
  inertia and the Rayleigh damping forces (the static reactions do not).

OpenSees keeps one global model per process: one live :class:`OpenSeesStructure` per process is enforced (the
structure node's, a campaign worker's; the offline simulation builds one at a time). The Linux wheel's RUNPATH
misses its bundled ``libblas.so.3`` (OpenSeesPy issue 319): :func:`import_opensees` loads it first.

OpenSees is licensed for education, research and not-for-profit use (its copyright notice).
"""

from __future__ import annotations

import ctypes
import importlib.util
import math
import os
import runpy
import sys
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType

import numpy as np

from numerical_structure.errors import StructureModelError, StructureRuntimeError
from numerical_structure.structure import StructureResponse

#: Tags of what this module adds to the user's model (high, to stay clear of the user's own).
EXCITATION_TAG = 990_001
_LIVE: list[str] = []          # the file of the model this process holds, if any


def import_opensees() -> ModuleType:
    """``openseespy.opensees``, imported so that it works from the pip wheel on Linux (module docstring).

    Raises
    ------
    StructureModelError
        openseespy is not installed or cannot be loaded.
    """
    spec = importlib.util.find_spec('openseespylinux')
    if spec is not None and spec.origin:
        blas = Path(spec.origin).parent / 'lib' / 'libblas.so.3'
        if blas.is_file():
            # RTLD_GLOBAL: liblapack.so.3, which opensees.so needs, then finds libblas.so.3 already loaded.
            ctypes.CDLL(str(blas), mode=ctypes.RTLD_GLOBAL)
    try:
        import openseespy.opensees as ops
    except Exception as err:     # openseespy wraps every failure in a bare RuntimeError; keep its cause
        raise StructureModelError(f'openseespy cannot be imported ({err}); scripts/bootstrap installs it') from err
    return ops


def _fail(path: Path, what: str, err: BaseException | None = None) -> StructureModelError:
    detail = f': {type(err).__name__}: {err}' if err is not None else ''
    return StructureModelError(f'{path}: {what}{detail}')


class OpenSeesStructure:
    """The model of an OpenSeesPy file (module docstring) stepped by the table motion.

    Parameters
    ----------
    path : str or Path
        The ``.py`` file defining ``build_model(ops)``.
    dt : float
        Step [s].
    tolerance : float
        Norm of the displacement increment at which Newton's iterations stop [m].
    max_iterations : int
        Newton iterations per step before the step counts as not converged.

    Raises
    ------
    StructureModelError
        The file is missing, raises, returns no ``base_nodes``, a bad ``dof``, unknown nodes, or a model without
        mass; another OpenSees model is live in this process.
    """

    def __init__(self, path: str | Path, dt: float, tolerance: float = 1e-10, max_iterations: int = 25) -> None:
        self.path = Path(path)
        self.dt = float(dt)
        self.tolerance = float(tolerance)
        self.max_iterations = int(max_iterations)
        self.ops = import_opensees()
        if _LIVE:
            raise StructureModelError(
                f'{self.path}: an OpenSees model ({_LIVE[0]}) is already live in this process; OpenSees keeps one '
                f'model per process, so each structure needs its own process')
        self.info = self._build()
        _LIVE.append(str(self.path))
        self._closed = False
        self._step = 0
        self._mass = self._total_mass()
        if not self._mass > 0.0:
            self.close()
            raise _fail(self.path, f'the model has no mass in the excitation DOF {self.dof}: nothing would load '
                                   'the table (give the floors mass with ops.mass or the elements\' mass density)')
        self._setup_analysis()

    # -- building ---------------------------------------------------------------------------------------------
    def _build(self) -> dict:
        ops = self.ops
        if not self.path.is_file():
            raise StructureModelError(f'{self.path}: no such structure model file')
        try:
            namespace = runpy.run_path(str(self.path))
        except Exception as err:
            raise _fail(self.path, 'the file raised while it was read', err) from err
        build = namespace.get('build_model')
        if not callable(build):
            raise _fail(self.path, 'defines no function build_model(ops)')
        ops.wipe()
        try:
            info = build(ops)
        except Exception as err:
            ops.wipe()
            raise _fail(self.path, 'build_model(ops) raised', err) from err
        try:
            return self._checked(info)
        except StructureModelError:
            ops.wipe()
            raise

    def _checked(self, info: object) -> dict:
        ops = self.ops
        if not isinstance(info, dict):
            raise _fail(self.path, f'build_model(ops) must return a dict with base_nodes and dof, got '
                                   f'{type(info).__name__}')
        nodes = set(ops.getNodeTags())
        base = info.get('base_nodes')
        if isinstance(base, int):
            base = [base]
        if not base or not all(isinstance(n, int) for n in base):
            raise _fail(self.path, 'build_model(ops) returned no base_nodes (a non-empty list of node tags whose '
                                   'reactions sum to the base shear)')
        dof = info.get('dof')
        if not isinstance(dof, int) or dof < 1:
            raise _fail(self.path, f'dof must be the excitation DOF, an integer >= 1 (1-based), got {dof!r}')
        floors = info.get('floor_nodes') or []
        for role, tags in (('base_nodes', base), ('floor_nodes', floors)):
            missing = [n for n in tags if n not in nodes]
            if missing:
                raise _fail(self.path, f'{role} {missing} are not nodes of the model')
        for n in base:
            if dof > len(ops.nodeDisp(n)):
                raise _fail(self.path, f'dof {dof} is not a DOF of base node {n} (it has {len(ops.nodeDisp(n))})')
        self.base_nodes = list(base)
        self.dof = dof
        self.floor_nodes = list(floors)
        return info

    def _total_mass(self) -> float:
        ops = self.ops
        return float(sum(ops.nodeMass(n, self.dof) for n in ops.getNodeTags() if n not in self.base_nodes))

    def _setup_analysis(self) -> None:
        ops = self.ops
        if ops.getPatterns():
            # the excitation runs on the domain's pseudo-time: a time-varying pattern of the model would follow it
            ops.loadConst('-time', 0.0)
        for n in self.base_nodes:
            ops.remove('sp', n, self.dof)             # the fix in the excitation direction, replaced by:
        ops.timeSeries('Linear', EXCITATION_TAG)
        ops.pattern('Plain', EXCITATION_TAG, EXCITATION_TAG)
        for n in self.base_nodes:
            ops.sp(n, self.dof, 1.0)
        ops.constraints('Transformation')
        ops.numberer('RCM')
        ops.system('BandGeneral')
        ops.test('NormDispIncr', self.tolerance, self.max_iterations)
        ops.algorithm('Newton')
        ops.integrator('Newmark', 0.5, 0.25)
        ops.analysis('Transient')
        self._masses = [ops.nodeMass(n, self.dof) for n in self.floor_nodes]
        self._v0 = 0.0

    # -- the Structure interface ------------------------------------------------------------------------------
    @property
    def mass(self) -> float:
        return self._mass

    @property
    def storeys(self) -> int:
        return max(1, len(self.floor_nodes))

    @property
    def yielded_steps(self) -> int | None:
        # OpenSees does not say when a material yields: None ("not known"), never a 0 that reads as "elastic"
        return None

    def step(self, table_displacement: float, table_velocity: float,
             table_acceleration: float = 0.0) -> StructureResponse:
        """One ``analyze(1, dt)`` to the table displacement; the base shear from the dynamic reactions.

        Raises
        ------
        StructureRuntimeError
            The analysis did not converge, or gave a non-finite base shear.
        """
        ops = self.ops
        dof = self.dof
        for n in self.base_nodes:
            ops.setNodeVel(n, dof, self._v0, '-commit')
        ops.setTime(table_displacement - self.dt)        # the pseudo-time ends the step at the displacement
        k = self._step
        if ops.analyze(1, self.dt) != 0:
            raise StructureRuntimeError(f'{self.path}: the OpenSees analysis did not converge at step {k} '
                                        f'(t = {k * self.dt:.3f} s, table displacement {table_displacement:.6g} m)')
        self._step = k + 1
        self._v0 = table_velocity
        ops.reactions('-dynamic')
        force = -sum(ops.nodeReaction(n, dof) for n in self.base_nodes)
        if not math.isfinite(force):
            raise StructureRuntimeError(f'{self.path}: the base shear is not finite at step {k}')
        floors = self.floor_nodes
        if not floors:
            return StructureResponse(force, 0.0, force, (0.0,), (force,), (0.0,))
        disp = [ops.nodeDisp(n, dof) for n in floors]
        acc = [ops.nodeAccel(n, dof) for n in floors]
        below = [table_displacement] + disp[:-1]
        drifts = tuple(d - b for d, b in zip(disp, below))
        shears = []
        total = 0.0
        for m, a in zip(reversed(self._masses), reversed(acc)):
            total -= m * a
            shears.append(total)
        shears.reverse()
        return StructureResponse(force, drifts[0], shears[0], drifts, tuple(shears), tuple(acc))

    def reset(self) -> None:
        """Rebuild the model from its file (OpenSees' own revert does not reset every material)."""
        self.close()
        self.info = self._build()
        _LIVE.append(str(self.path))
        self._closed = False
        self._step = 0
        self._setup_analysis()

    def close(self) -> None:
        if not getattr(self, '_closed', True):
            self.ops.wipe()
            self._closed = True
            _LIVE.clear()

    # -- the linearisation for the controller's model ---------------------------------------------------------
    def linearization(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``M``, ``C``, ``K`` over ``[y0, free DOFs]`` of the model as built (initial stiffness), the base nodes
        moving together in the excitation DOF as ``y0``: the structure of the controller's model (Eq. 13).

        The model is rebuilt with the base free in the excitation DOF and its matrices assembled by OpenSees'
        ``GimmeMCK`` integrator; massless DOFs (the rotations of a frame) are condensed out statically (Guyan:
        exact for the stiffness, and for the damping when it is mass- or stiffness-proportional). The structure
        is then rebuilt at rest for stepping.
        """
        ops = self.ops
        self.close()
        self.info = self._build()
        _LIVE.append(str(self.path))
        self._closed = False
        try:
            with _quiet_stderr():
                for n in self.base_nodes:
                    ops.remove('sp', n, self.dof)
                matrices = {}
                eqs: dict[int, list[int]] = {}
                for name, factors in (('M', (1.0, 0.0, 0.0)), ('C', (0.0, 1.0, 0.0)), ('K', (0.0, 0.0, 1.0))):
                    ops.wipeAnalysis()
                    ops.constraints('Transformation')
                    ops.numberer('Plain')
                    ops.system('FullGeneral')
                    ops.test('NormDispIncr', 1.0, 1)
                    ops.algorithm('Linear')
                    ops.integrator('GimmeMCK', *factors)
                    ops.analysis('Transient')
                    ops.analyze(1, 0.0)
                    size = ops.systemSize()
                    matrices[name] = np.array(ops.printA('-ret'), dtype=float).reshape(size, size)
                    eqs = {n: ops.nodeDOFs(n) for n in ops.getNodeTags()}
                ops.wipeAnalysis()
        finally:
            self.reset()
        base_eqs = sorted({eqs[n][self.dof - 1] for n in self.base_nodes})
        if any(e < 0 for e in base_eqs):
            raise _fail(self.path, f'the base nodes {self.base_nodes} are constrained in the excitation DOF '
                                   f'{self.dof} by more than their fix (an equalDOF or a rigid link?)')
        size = matrices['M'].shape[0]
        others = [i for i in range(size) if i not in base_eqs]
        # x_all = gamma @ [y0, x_others]: every base equation moves with y0
        gamma = np.zeros((size, 1 + len(others)))
        gamma[base_eqs, 0] = 1.0
        gamma[others, range(1, 1 + len(others))] = 1.0
        m, c, k = (gamma.T @ matrices[name] @ gamma for name in ('M', 'C', 'K'))
        return _condense_massless(m, c, k)


@contextmanager
def _quiet_stderr():
    """Silence OpenSees' own output (file descriptor 2) for a while: assembling M, C and K with GimmeMCK runs an
    analysis whose solve of the (singular) matrix fails by design and says so."""
    sys.stderr.flush()
    saved = os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)


def _condense_massless(m: np.ndarray, c: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Guyan condensation of the DOFs without mass (index 0, the base, is always kept)."""
    keep = [0] + [i for i in range(1, m.shape[0]) if abs(m[i, i]) > 0.0 or np.any(m[i] != 0.0)]
    drop = [i for i in range(m.shape[0]) if i not in keep]
    if not drop:
        return m, c, k
    t = np.zeros((m.shape[0], len(keep)))
    t[keep, range(len(keep))] = 1.0
    t[np.ix_(drop, range(len(keep)))] = -np.linalg.solve(k[np.ix_(drop, drop)], k[np.ix_(drop, keep)])
    return t.T @ m @ t, t.T @ c @ t, t.T @ k @ t
