"""Benchmark (not a test): what the compiled steps beside the cores cost and give.

    scripts/bench bench/kernel_cost.py [--repeat N]

For each core with a compiled step (the SDOF structure on its hold integrator and Eq. 11 spring, the Eq. 6 fusion,
the NSBC controller, the table with the paper's SDOF mounted, the interlocks' fast path): the time of one step in
Python and in its kernel (the package's ``_kernels`` module over 40 000 steps, the state read once), medians of
``--repeat`` runs side by side, each on a fresh core (and the offline loop composing them, on the Kobe case,
medians of at least 30 runs); the kernel's time includes reading the state and handing it back (for the controller:
its prepared feed-forward and reference, 40 000 values each). Then the build: the time to compile each kernel
module with the project's flags (``discrete_time.kernel_build.extension_args``, setuptools' ``build_ext`` into a
temporary directory, one compiler process per module as colcon runs it), and the compiler it used. Prints a table;
numbers scale with the machine's speed (``platform_probe.speed``, measured before and after).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

import numpy as np

from platform_probe import speed

ROOT = Path(__file__).resolve().parents[1]
STEPS = 40_000
DT = 0.001


def _motion() -> tuple[list[float], list[float], list[float]]:
    t = np.arange(STEPS) * DT
    y = 0.08 * (np.sin(2 * np.pi * 1.3 * t) + 0.3 * np.sin(2 * np.pi * 7.1 * t))
    v = np.gradient(y, DT)
    return y.tolist(), v.tolist(), np.gradient(v, DT).tolist()


def _time(make, fn, repeat: int) -> float:
    """Median time of ``fn(make())``, each run on a fresh core made before its clock starts."""
    runs = []
    for _ in range(repeat):
        core = make()
        t0 = time.perf_counter()
        fn(core)
        runs.append(time.perf_counter() - t0)
    return statistics.median(runs)


def cores(repeat: int) -> list[tuple[str, float, float]]:
    """(core, Python ns/step, kernel ns/step), each on fresh cores per run."""
    from nsbc_controller import _kernels as controller_kernels
    from nsbc_controller.controller import SignalBasedController
    from nsbc_controller.linear_model import DiscreteAccelerationModel, PhysicalModel
    from ground_motion.records import synthetic_motion
    from numerical_structure import _kernels as structure_kernels
    from numerical_structure.sdof import SDOFStructure, StructureParameters
    from numerical_structure.velocity import VelocityFusion
    from table_plant import _kernels as plant_kernels
    from table_plant.models import TableParameters, TablePlant
    from table_plant.safety import SafetyMonitor, SafetySettings

    y, v, a = _motion()
    zeros = [0.0] * STEPS
    reference = synthetic_motion(duration=STEPS * DT).acceleration
    model = DiscreteAccelerationModel.from_physical(PhysicalModel(), DT)
    inputs = np.column_stack([np.asarray(y) * 0.5, np.zeros(STEPS), np.zeros(STEPS), np.zeros(STEPS)]).ravel().tolist()
    outputs = np.column_stack([np.asarray(y) * 0.5, np.asarray(a) * 0.3]).ravel().tolist()
    cases = {
        'SDOF structure, Eq. 11 spring (numerical_structure)': (
            lambda: SDOFStructure(StructureParameters(nonlinear=True), DT),
            lambda s: [s.step(y[k], v[k], a[k]) for k in range(STEPS)],
            lambda s: structure_kernels.sdof_run(s.kernel_state(), y, v)),
        'Eq. 6 velocity fusion (numerical_structure)': (
            lambda: VelocityFusion(DT, 1.0),
            lambda f: [f.update(y[k], a[k]) for k in range(STEPS)],
            lambda f: structure_kernels.fusion_run(f.kernel_state(), y, a)),
        'NSBC controller (nsbc_controller)': (
            lambda: SignalBasedController(reference, model),
            lambda c: [c.update(k, a[k]) for k in range(STEPS)],
            lambda c: controller_kernels.controller_run(c.kernel_state(), a)),
        'table with the SDOF mounted (table_plant)': (
            lambda: TablePlant(TableParameters(), structure=StructureParameters(nonlinear=True)),
            lambda p: [p.step(0.5 * y[k]) for k in range(STEPS)],
            lambda p: plant_kernels.plant_run(p.kernel_state(), [0.5 * x for x in y], zeros, zeros, zeros)),
        'interlocks, fast path (table_plant)': (
            lambda: SafetyMonitor(SafetySettings(), DT),
            lambda m: [(m.check_inputs(k, inputs[4 * k]), m.check_outputs(k, outputs[2 * k], outputs[2 * k + 1]))
                       for k in range(STEPS)],
            lambda m: plant_kernels.monitor_run(m.kernel_state(), inputs, outputs)),
    }
    rows = []
    for name, (make, python, kernel) in cases.items():
        py = _time(make, python, repeat)
        kc = _time(make, kernel, repeat)
        rows.append((name, py / STEPS * 1e9, kc / STEPS * 1e9))
        print(f'  {name}: Python {rows[-1][1]:.0f} ns/step, kernel {rows[-1][2]:.0f} ns/step', file=sys.stderr)
    return rows


def whole_loop(repeat: int) -> tuple[float, int]:
    """Median seconds of the offline loop's ``run`` (the kernels composed) on the Kobe NS case (0-40 s, 100 %,
    nonlinear NSBC, mounted; the built-in motion without ../shared), and its steps."""
    from shake_table_experiment import compiled, simulation
    from shake_table_experiment.case import Case
    from shake_table_studies.campaign import kobe_ns_path
    path = kobe_ns_path()
    case = Case(record=str(path) if path.is_file() else None, amplitude=1.0, window=(0.0, 40.0))
    ref = case.reference().acceleration
    spec = compiled.kernel_spec(case, ref, *simulation._parts(case, ref))
    out = np.zeros((len(compiled.ROWS), spec.steps))
    return _time(lambda: spec, lambda s: compiled._offline_loop.run(s, out), repeat), spec.steps


def build_times() -> list[tuple[str, float]]:
    """(module, seconds to compile and link it), each in a fresh temporary directory."""
    from setuptools import Distribution, Extension

    from discrete_time.kernel_build import extension_args
    modules = [('numerical_structure._kernels', 'numerical_structure', ('discrete_time',)),
               ('nsbc_controller._kernels', 'nsbc_controller', ('discrete_time',)),
               ('table_plant._kernels', 'table_plant', ('discrete_time', 'numerical_structure')),
               ('shake_table_experiment._offline_loop', 'shake_table_experiment',
                ('discrete_time', 'numerical_structure', 'nsbc_controller', 'table_plant'))]
    out = []
    for name, package, deps in modules:
        here = ROOT / 'src' / package
        source = f'{package}/{name.split(".")[1]}.c'
        ext = Extension(name, [str(here / source)], **extension_args(here, *deps))
        with tempfile.TemporaryDirectory() as tmp:
            dist = Distribution({'name': package, 'ext_modules': [ext]})
            cmd = dist.get_command_obj('build_ext')
            cmd.build_temp = str(Path(tmp) / 'temp')
            cmd.build_lib = str(Path(tmp) / 'lib')
            cmd.force = True
            cmd.ensure_finalized()
            t0 = time.perf_counter()
            cmd.run()
            out.append((name, time.perf_counter() - t0))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=5, help='runs per measurement (median reported)')
    args = parser.parse_args()
    before = speed()['loop_ns_per_iteration']
    rows = cores(args.repeat)
    loop_s, loop_steps = whole_loop(max(args.repeat, 30))
    builds = build_times()
    after = speed()['loop_ns_per_iteration']
    print(f'machine: {platform.machine()}, Python {platform.python_version()}, compiler '
          f'{sysconfig.get_config_var("CC")}, speed probe {before:.1f} ns before, {after:.1f} after; {STEPS} steps, '
          f'medians of {args.repeat}')
    print(f'{"core":55s} {"Python [ns/step]":>17s} {"kernel [ns/step]":>17s} {"ratio":>7s}')
    for name, py, kc in rows:
        print(f'{name:55s} {py:17.0f} {kc:17.0f} {py / kc:6.0f}x')
    print(f'{"the offline loop, Kobe NS 0-40 s, nonlinear NSBC, mounted":55s} {"":>17s} '
          f'{loop_s / loop_steps * 1e9:17.0f}   ({loop_s * 1e3:.2f} ms for {loop_steps} steps, median of '
          f'{max(args.repeat, 30)})')
    print(f'{"build (compile and link)":55s} {"[s]":>17s}')
    for name, seconds in builds:
        print(f'{name:55s} {seconds:17.2f}')
    print(f'{"all kernels":55s} {sum(s for _, s in builds):17.2f}')


if __name__ == '__main__':
    main()
