"""Benchmark (not a test): wall time and real-time factor of the offline simulation.

    scripts/bench bench/offline_speed.py [--repeat N] [--profile]

Runs the 40 s nonlinear NSBC case (JMA Kobe NS when ../shared has it, else the built-in synthetic motion) and
the other Table 1 kinds side by side in one process, and prints median wall times and real-time factors; then
the real-time factor of the lockstep graph. With --profile it also prints where the time goes (cProfile, top
functions by own time). The machine's Python speed (``platform_probe.speed``, ns per loop iteration) is measured
before and after: the real-time factors scale with it, and on the shared development machine it has varied 2-5x
within an hour.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import platform
import pstats
import statistics
import time
from pathlib import Path

from platform_probe import speed
from shake_table_bringup.campaign import kobe_ns_path
from shake_table_bringup.case import Case
from shake_table_bringup.simulation import simulate

KOBE = kobe_ns_path()


def lockstep_factor(duration: float = 10.0) -> dict:
    """Real-time factor of the lockstep graph (all nodes composed), from start of step 0 to the last step."""
    import tempfile

    import numpy as np

    from metrics.analysis import read_run
    from shake_table_bringup.launch import run_graph
    with tempfile.TemporaryDirectory() as tmp:
        out = run_graph(Case(mode='nde'), Path(tmp) / 'run', clock='lockstep', launch='composed',
                        duration=duration)
        stamps = read_run(out.out_dir / 'bag').topics['/table/state'].stamps
    wall = float(np.nanmax(stamps) - np.nanmin(stamps))
    return {'experiment_s': duration, 'wall_s': wall, 'real_time_factor': duration / wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=5, help='runs per case (median reported)')
    parser.add_argument('--profile', action='store_true', help='profile the nonlinear NSBC case once')
    args = parser.parse_args()
    record = str(KOBE) if KOBE.is_file() else None
    kinds = [('nonlinear', 'nsbc'), ('nonlinear', 'ibc'), ('linear', 'ibc')]
    speed_before = speed(repeat=3)['loop_ns_per_iteration']
    cases = {}
    for structure, controller in kinds:
        case = Case(record=record, amplitude=1.0, structure=structure, controller=controller, window=(0.0, 40.0))
        walls, sims = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            r = simulate(case)
            walls.append(time.perf_counter() - t0)
            sims.append(r.wall_time)
        duration = r.steps * 0.001
        key = f'{structure} {controller}'
        cases[key] = {
            'experiment_s': duration,
            'median_total_wall_s': statistics.median(walls),
            'median_loop_wall_s': statistics.median(sims),
            'real_time_factor_total': duration / statistics.median(walls),
            'real_time_factor_loop': duration / statistics.median(sims),
            'yielded_steps': r.yielded_steps,
        }
    results = {'speed_ns_before': speed_before, **cases, 'speed_ns_after': speed(repeat=3)['loop_ns_per_iteration']}
    print(f'machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, '
          f'{results["speed_ns_before"]:.0f} ns per loop iteration before, {results["speed_ns_after"]:.0f} after; '
          f'record: {"JMA Kobe NS 0-40 s" if record else "built-in synthetic 40 s"}, 100 %')
    print(f'{"case":16s} {"total [s]":>10s} {"loop [s]":>9s} {"RTF total":>10s} {"RTF loop":>9s} {"yield steps":>12s}')
    for key, v in cases.items():
        print(f'{key:16s} {v["median_total_wall_s"]:10.3f} {v["median_loop_wall_s"]:9.3f} '
              f'{v["real_time_factor_total"]:10.0f} {v["real_time_factor_loop"]:9.0f} {v["yielded_steps"]:12d}')
    lockstep = lockstep_factor()
    print(f'lockstep graph (composed, NDE, built-in motion, 10 s): {lockstep["wall_s"]:.2f} s wall, '
          f'{lockstep["real_time_factor"]:.1f}x real time')
    results['lockstep graph'] = lockstep
    print(json.dumps(results))
    if args.profile:
        case = Case(record=record, amplitude=1.0, structure='nonlinear', controller='nsbc', window=(0.0, 40.0))
        prof = cProfile.Profile()
        prof.enable()
        simulate(case)
        prof.disable()
        pstats.Stats(prof).sort_stats('tottime').print_stats(12)


if __name__ == '__main__':
    main()
