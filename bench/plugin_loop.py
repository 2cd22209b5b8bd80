"""Benchmark (not a test): a controller of the contract in the compiled offline loop (issue 40, point 1).

    scripts/bench bench/plugin_loop.py [--runs 5] [--controllers nsbc examples/controllers/nsbc_plugin.py ...]

JMA Kobe NS 0-40 s at 80 %, nonlinear structure, NDE (40 000 steps). For each controller, medians of ``--runs``
in one warm process, run side by side: the compiled loop's time, the time its update calls took inside it (a
controller of the contract: its own ``update``, measured around the call), the loop's time less that per step (what
the loop costs beside the controller), and the Python loop's time for the same case (``simulate(compiled=False)``,
its step loop). The target (issue 40): the compiled loop less the controller's update within 1 us a step.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--runs', type=int, default=5, help='runs of each controller (default 5)')
    p.add_argument('--controllers', nargs='+', default=['nsbc', 'examples/controllers/nsbc_plugin.py',
                                                        'examples/controllers/tvc.py', 'examples/controllers/ats.py'])
    args = p.parse_args()
    from shake_table_experiment import compiled
    from shake_table_experiment.case import Case
    from shake_table_experiment.simulation import _parts, simulate
    from shake_table_studies.campaign import kobe_record
    record = kobe_record(None)
    print('| controller | compiled loop [ms] | its update [ms] | loop less update [us/step] | Python loop [ms] | '
          'Python / compiled |')
    print('|---|---|---|---|---|---|')
    for name in args.controllers:
        case = Case(record=record, amplitude=0.8, structure='nonlinear', controller=name, mode='nde',
                    window=(0.0, 40.0))
        ref = case.reference().acceleration
        loop, update, python = [], [], []
        for _ in range(args.runs):
            spec = compiled.kernel_spec(case, ref, *_parts(case, ref))
            if spec is None:
                print(f'{name}: the compiled loop does not cover it', file=sys.stderr)
                return 2
            run = compiled.run_kernel(spec)
            loop.append(run.wall_time)
            update.append(run.update_time)
            python.append(simulate(case, compiled=False).wall_time)
        n = ref.size
        w, u, py = statistics.median(loop), statistics.median(update), statistics.median(python)
        less = statistics.median((a - b) / n * 1e6 for a, b in zip(loop, update))
        print(f'| {name} | {w * 1e3:.1f} | {u * 1e3:.1f} | {less:.2f} | {py * 1e3:.0f} | {py / w:.1f}x |',
              flush=True)
    return 0


if __name__ == '__main__':
    t0 = time.perf_counter()
    rc = main()
    print(f'({time.perf_counter() - t0:.0f} s)')
    sys.exit(rc)
