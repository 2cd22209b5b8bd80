"""Benchmark (not a test): the per-step cost of each controller, and the contract's overhead.

    scripts/bench bench/controller_step.py [--repeat N]

Each built-in and each example controller answers 40 000 table states of the Kobe NS case (0-40 s, 100 %; the
built-in motion without ../shared), in the step interface the experiment loop and the controller node call
(``update(step, acceleration, displacement, command, disturbance)``): the built-ins directly
(``SignalBasedController``), the examples through the contract (``ContractController``: the state view, the call,
the answer's checks). Medians of ``--repeat`` runs, each on a freshly made controller; making it is timed apart.
The overhead of the contract is the plug-in form of a built-in against the built-in itself.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from platform_probe import speed
from shake_table_experiment.case import Case
from shake_table_experiment.simulation import build_controller
from shake_table_studies.campaign import kobe_ns_path

EXAMPLES = Path(__file__).resolve().parents[1] / 'examples' / 'controllers'


def measure(controller: str, repeat: int) -> tuple[float, float, int]:
    """(median seconds to make it, median ns per step, steps)."""
    path = kobe_ns_path()
    case = Case(record=str(path) if path.is_file() else None, amplitude=1.0, mode='nde', controller=controller,
                window=(0.0, 40.0) if path.is_file() else None)
    ref = case.reference().acceleration
    rng = np.random.default_rng(1)
    acc = (ref + 0.05 * rng.standard_normal(ref.size)).tolist()
    disp = (0.01 * rng.standard_normal(ref.size)).tolist()
    makes, steps = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        ctl = build_controller(case, ref)
        t1 = time.perf_counter()
        update = ctl.update
        for k in range(ref.size):
            update(k, acc[k], disp[k], 0.0, 0.0)
        t2 = time.perf_counter()
        makes.append(t1 - t0)
        steps.append((t2 - t1) / ref.size)
    return statistics.median(makes), statistics.median(steps) * 1e9, ref.size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=5, help='runs per controller (median reported)')
    args = parser.parse_args()
    before = speed()['loop_ns_per_iteration']
    controllers = ['nsbc', str(EXAMPLES / 'nsbc_plugin.py'), 'ibc', str(EXAMPLES / 'ibc_plugin.py')]
    rows = {c: measure(c, args.repeat) for c in controllers}
    after = speed()['loop_ns_per_iteration']
    steps = next(iter(rows.values()))[2]
    print(f'machine: {platform.machine()}, Python {platform.python_version()}, speed probe {before:.1f} ns before, '
          f'{after:.1f} after; {steps} steps, medians of {args.repeat}')
    print(f'{"controller":28s} {"make [ms]":>10s} {"step [ns]":>10s}')
    for c, (make, step, _) in rows.items():
        print(f'{Path(c).name:28s} {make * 1e3:10.1f} {step:10.0f}')
    for builtin in ('nsbc', 'ibc'):
        plugin = rows[str(EXAMPLES / f'{builtin}_plugin.py')][1]
        print(f'the contract\'s overhead, {builtin}: {plugin - rows[builtin][1]:.0f} ns/step '
              f'({plugin / rows[builtin][1]:.2f}x the built-in\'s step)')


if __name__ == '__main__':
    main()
