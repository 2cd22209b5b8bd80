"""Benchmark (not a test): timing of the NDE graph in each configuration, side by side in one run.

    scripts/bench bench/loop_timing.py [--duration S] [--json FILE]

Configurations: one process per node vs composed in one process, each with rclpy's EventsExecutor (used by
the nodes) and with SingleThreadedExecutor (the baseline). Case: the default run (built-in motion, nonlinear
structure, NSBC, NDE, wall clock). Every figure comes from the run's bag (``summary.json``). Before each
configuration the machine's Python speed is measured (``platform_probe.speed``, ns per loop iteration): on the
shared development machine it has varied 2-5x within an hour, and every figure of the graph moves with it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
from dataclasses import replace
from pathlib import Path

from platform_probe import speed
from shake_table_bringup.case import Case
from shake_table_bringup.launch import run_graph
from table_plant.safety import SafetySettings

CONFIGS = [('processes', 'events'), ('composed', 'events'), ('processes', 'single'), ('composed', 'single')]
COLUMNS = [('speed_ns', 'speed ns', '.0f'), ('mean_rate_hz', 'rate Hz', '.2f'), ('period_p50_ms', 'p50 ms', '.3f'),
           ('period_p99_ms', 'p99 ms', '.3f'),
           ('period_max_ms', 'max ms', '.1f'), ('periods_over_1_5ms', '>1.5ms', 'd'), ('periods_over_2ms', '>2ms', 'd'),
           ('answered_within_tick', 'in tick', '.4f'), ('hop_structure_p50_ms', 'str p50', '.3f'),
           ('hop_structure_p99_ms', 'str p99', '.3f'), ('hop_controller_p50_ms', 'ctl p50', '.3f'),
           ('hop_controller_p99_ms', 'ctl p99', '.3f'), ('lost_messages', 'lost', 'd')]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=20.0, help='seconds per configuration')
    parser.add_argument('--json', help='also write the results here')
    args = parser.parse_args()
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for launch, executor in CONFIGS:
            os.environ['SHAKE_TABLE_EXECUTOR'] = executor
            speed_ns = speed(repeat=3)['loop_ns_per_iteration']
            # The timing is measured, not guarded: a watchdog of 100 s lets every configuration run its course.
            case = Case(mode='nde', safety=replace(SafetySettings(), watchdog_steps=100_000))
            s = run_graph(case, Path(tmp) / f'{launch}-{executor}', clock='wall', launch=launch,
                          duration=args.duration).summary
            results[f'{launch}/{executor}'] = ({k: s.get(k) for k, _, _ in COLUMNS} | {'speed_ns': speed_ns}
                                               | {'cpu_s': s.get('cpu_s'), 'S_t': s.get('S_t')})
    os.environ.pop('SHAKE_TABLE_EXECUTOR', None)
    print(f'machine: {os.cpu_count()} cores, {platform.machine()}, Python {platform.python_version()}; '
          f'{args.duration:g} s per configuration')
    print(f'{"configuration":22s}' + ''.join(f'{h:>9s}' for _, h, _ in COLUMNS))
    for name, r in results.items():
        cells = ''.join(f'{format(r[k], f) if r[k] is not None else "n/a":>9s}' for k, _, f in COLUMNS)
        print(f'{name:22s}{cells}')
    for name, r in results.items():
        print(f'{name}: CPU s per node {r["cpu_s"]}, S_t {r["S_t"]:.2f}')
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    print(json.dumps(results))


if __name__ == '__main__':
    main()
