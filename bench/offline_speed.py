"""Benchmark (not a test): wall time and real-time factor of the offline simulation.

    scripts/bench bench/offline_speed.py [--repeat N] [--profile]
    scripts/bench bench/offline_speed.py --baseline REV [--repeat N]

Runs the 40 s nonlinear NSBC case (JMA Kobe NS when ../shared has it, else the built-in synthetic motion) and
the other Table 1 kinds side by side in one process, and prints median wall times and real-time factors (of the
compiled step loop, and the Python loop's time on the same case: ``simulate(case, compiled=False)``); then
the real-time factor of the lockstep graph. With --profile it also prints where the time goes (cProfile, top
functions by own time). The machine's Python speed (``platform_probe.speed``, ns per loop iteration) is measured
before and after: the real-time factors scale with it, and on the shared development machine it has varied 2-5x
within an hour.

With ``--baseline REV``: ``shake-table simulate`` of Kobe 0-40 s, nonlinear NSBC, as a whole process (start-up
included: ``python -m shake_table_bringup.cli simulate ... --json``, timed from outside) in this checkout and in
REV (built in a temporary directory, bench/baseline.py), in turn, ``--repeat`` runs each after one untimed run
per side (which writes the byte code of a fresh checkout); the step loop's time is the run's own ``wall_time_s``.
Medians and their ratio, and the scores each side computed.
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
from shake_table_studies.campaign import kobe_ns_path
from shake_table_experiment.case import Case
from shake_table_experiment.simulation import simulate

KOBE = kobe_ns_path()


def lockstep_factor(duration: float = 10.0) -> dict:
    """Real-time factor of the lockstep graph (all nodes composed), from start of step 0 to the last step."""
    import tempfile

    import numpy as np

    from metrics.analysis import read_run
    from shake_table_launch.launch import run_graph
    with tempfile.TemporaryDirectory() as tmp:
        out = run_graph(Case(mode='nde'), Path(tmp) / 'run', clock='lockstep', launch='composed',
                        duration=duration)
        stamps = read_run(out.out_dir / 'bag').topics['/table/state'].stamps
    wall = float(np.nanmax(stamps) - np.nanmin(stamps))
    return {'experiment_s': duration, 'wall_s': wall, 'real_time_factor': duration / wall}


def compare(rev: str, repeat: int) -> None:
    """Whole-process ``simulate`` (Kobe 0-40 s, nonlinear NSBC) of this checkout and of ``rev``, in turn."""
    import sys

    from baseline import baseline, current, median
    if not KOBE.is_file():
        raise SystemExit(f'--baseline needs the JMA Kobe record at {KOBE}')
    sides = [baseline(rev), current()]
    argv = [sys.executable, '-m', 'shake_table_bringup.cli', 'simulate', '--record', str(KOBE), '--window', '0',
            '40', '--structure', 'nonlinear', '--controller', 'nsbc', '--json']
    runs: dict[str, list[tuple[float, float]]] = {side.name: [] for side in sides}
    scores = {}
    for side in sides:              # untimed: byte code written, files in the page cache
        out = side.run(argv, timeout=300, capture_output=True, text=True, check=True)
        summary = json.loads(out.stdout.strip().splitlines()[-1])
        scores[side.name] = (summary['S_t'], summary['S_f'])
    probe = [speed(repeat=3)['loop_ns_per_iteration']]
    for i in range(repeat):
        for side in sides:
            t0 = time.perf_counter()
            out = side.run(argv, timeout=300, capture_output=True, text=True, check=True)
            whole = time.perf_counter() - t0
            loop = json.loads(out.stdout.strip().splitlines()[-1])['wall_time_s']
            runs[side.name].append((whole, loop))
            print(f'run {i + 1}/{repeat} {side.name}: whole process {whole:.3f} s, step loop {loop:.3f} s',
                  file=sys.stderr, flush=True)
    probe.append(speed(repeat=3)['loop_ns_per_iteration'])
    base, cur = (runs[s.name] for s in sides)
    print(f'machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, speed probe '
          f'{probe[0]:.1f} ns before, {probe[1]:.1f} after; simulate, JMA Kobe NS 0-40 s, 100 %, nonlinear NSBC, '
          f'mounted; medians of {repeat} runs each, measured in turn')
    print(f'{"":26s}{sides[0].name:>18s}{"current":>12s}{"speedup":>9s}')
    for name, idx in (('whole process [s]', 0), ('step loop [s]', 1)):
        b, c = median([r[idx] for r in base]), median([r[idx] for r in cur])
        print(f'{name:26s}{b:18.3f}{c:12.3f}{b / c:9.2f}')
    for name, rows in (('baseline', base), ('current', cur)):
        print(f'step loop real-time factor, {name}: {40.0 / median([r[1] for r in rows]):.0f}x')
    for side in sides:
        print(f'scores, {side.name}: S_t {scores[side.name][0]:.6f} %, S_f {scores[side.name][1]:.6f} %')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=5, help='runs per case (median reported)')
    parser.add_argument('--profile', action='store_true', help='profile the nonlinear NSBC case once')
    parser.add_argument('--baseline', metavar='REV', help='compare the whole-process simulate with this revision')
    args = parser.parse_args()
    if args.baseline:
        compare(args.baseline, args.repeat)
        return
    record = str(KOBE) if KOBE.is_file() else None
    kinds = [('nonlinear', 'nsbc'), ('nonlinear', 'ibc'), ('linear', 'ibc')]
    speed_before = speed(repeat=3)['loop_ns_per_iteration']
    cases = {}
    for structure, controller in kinds:
        case = Case(record=record, amplitude=1.0, structure=structure, controller=controller, window=(0.0, 40.0))
        walls, sims, python_loop = [], [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            r = simulate(case)
            walls.append(time.perf_counter() - t0)
            sims.append(r.wall_time)
            python_loop.append(simulate(case, compiled=False).wall_time)
        duration = r.steps * 0.001
        key = f'{structure} {controller}'
        cases[key] = {
            'experiment_s': duration,
            'median_total_wall_s': statistics.median(walls),
            'median_loop_wall_s': statistics.median(sims),
            'real_time_factor_total': duration / statistics.median(walls),
            'real_time_factor_loop': duration / statistics.median(sims),
            'median_python_loop_wall_s': statistics.median(python_loop),
            'yielded_steps': r.yielded_steps,
        }
    results = {'speed_ns_before': speed_before, **cases, 'speed_ns_after': speed(repeat=3)['loop_ns_per_iteration']}
    print(f'machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, '
          f'{results["speed_ns_before"]:.0f} ns per loop iteration before, {results["speed_ns_after"]:.0f} after; '
          f'record: {"JMA Kobe NS 0-40 s" if record else "built-in synthetic 40 s"}, 100 %')
    print(f'{"case":16s} {"total [s]":>10s} {"loop [s]":>9s} {"RTF total":>10s} {"RTF loop":>9s} {"yield steps":>12s} '
          f'{"Python loop [s]":>16s}')
    for key, v in cases.items():
        print(f'{key:16s} {v["median_total_wall_s"]:10.3f} {v["median_loop_wall_s"]:9.3f} '
              f'{v["real_time_factor_total"]:10.0f} {v["real_time_factor_loop"]:9.0f} {v["yielded_steps"]:12d} '
              f'{v["median_python_loop_wall_s"]:16.3f}')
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
