"""Benchmark (not a test): timing of the NDE graph in each configuration, side by side in one run.

    scripts/bench bench/loop_timing.py [--duration S] [--json FILE]
    scripts/bench bench/loop_timing.py --baseline REV [--rounds N] [--duration S]
    scripts/bench bench/loop_timing.py --controllers nsbc examples/controllers/nsbc_plugin.py [--rounds N]

Configurations: one process per node vs composed in one process, each with rclpy's EventsExecutor (used by
the nodes) and with SingleThreadedExecutor (the baseline). With ``--baseline REV``: the default launch (grouped)
of this checkout and of REV (built in a temporary directory, bench/baseline.py), measured in turn, ``--rounds``
runs each, medians and their ratio; the loop process's CPU per step is ``cpu_s['loop']`` / steps. With
``--controllers A B ...``: the default launch of this checkout with each controller (a name or a file, the first
the reference of the ratio), in turn, ``--rounds`` runs each. Case: the
default run (built-in motion, nonlinear structure, NSBC, NDE, wall clock). Every figure comes from the run's bag (``summary.json``). Before each
configuration the machine's Python speed is measured (``platform_probe.speed``, ns per loop iteration): on the
shared development machine it has varied 2-5x within an hour, and every figure of the graph moves with it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

from platform_probe import speed
from table_plant.safety import SafetySettings

try:
    from shake_table_experiment.case import Case
    from shake_table_launch.launch import run_graph
except ImportError:     # a --baseline revision from before shake_table_bringup was split (issue 28)
    from shake_table_bringup.case import Case
    from shake_table_bringup.launch import run_graph

CONFIGS = [('processes', 'events'), ('composed', 'events'), ('processes', 'single'), ('composed', 'single')]
COLUMNS = [('speed_ns', 'speed ns', '.0f'), ('mean_rate_hz', 'rate Hz', '.2f'), ('period_p50_ms', 'p50 ms', '.3f'),
           ('period_p99_ms', 'p99 ms', '.3f'),
           ('period_max_ms', 'max ms', '.1f'), ('periods_over_1_5ms', '>1.5ms', 'd'), ('periods_over_2ms', '>2ms', 'd'),
           ('answered_within_tick', 'in tick', '.4f'), ('hop_structure_p50_ms', 'str p50', '.3f'),
           ('hop_structure_p99_ms', 'str p99', '.3f'), ('hop_controller_p50_ms', 'ctl p50', '.3f'),
           ('hop_controller_p99_ms', 'ctl p99', '.3f'), ('lost_messages', 'lost', 'd')]


def measure(launch: str, duration: float, out: Path, controller: str = 'nsbc') -> dict:
    """One wall-clock run of the default case in ``launch``: the summary's timing, CPU and steps."""
    # The timing is measured, not guarded: a watchdog of 100 s lets every configuration run its course.
    case = Case(mode='nde', safety=replace(SafetySettings(), watchdog_steps=100_000))
    if controller != 'nsbc':
        case = replace(case, controller=controller)
    speed_ns = speed(repeat=3)['loop_ns_per_iteration']
    s = run_graph(case, out, clock='wall', launch=launch, duration=duration).summary
    return ({k: s.get(k) for k, _, _ in COLUMNS} | {'speed_ns': speed_ns, 'cpu_s': s.get('cpu_s'),
                                                    'S_t': s.get('S_t'), 'steps': s.get('steps'),
                                                    'late_steps': s.get('late_steps'), 'status': s.get('status'),
                                                    'warnings': s.get('warnings', [])})


BASELINE_ROWS = [('loop CPU us/step', lambda r: 1e6 * r['cpu_s']['loop'] / r['steps'], '.0f'),
                 ('metrics CPU us/step', lambda r: 1e6 * r['cpu_s']['metrics'] / r['steps'], '.0f'),
                 ('late steps', lambda r: r['late_steps'], '.0f'), ('lost', lambda r: r['lost_messages'], '.0f'),
                 ('period p50 ms', lambda r: r['period_p50_ms'], '.3f'),
                 ('period p99 ms', lambda r: r['period_p99_ms'], '.3f'),
                 ('periods > 2 ms', lambda r: r['periods_over_2ms'], '.0f'),
                 ('answered in tick', lambda r: r['answered_within_tick'], '.4f'),
                 ('speed probe ns', lambda r: r['speed_ns'], '.1f')]


def compare(revs: list[str], rounds: int, duration: float, json_path: str | None) -> None:
    """The default launch of this checkout and of each of ``revs``, in turn, ``rounds`` runs each; the ratio is
    this checkout's figure over the first revision's."""
    from baseline import baseline, current, median
    sides = [baseline(rev) for rev in revs] + [current()]
    runs: dict[str, list[dict]] = {side.name: [] for side in sides}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(rounds):
            for side in sides:
                out = Path(tmp) / f'{i}-{side.name.replace(" ", "_")}.json'
                side.run([sys.executable, str(Path(__file__).resolve()), '--one', 'grouped', '--duration',
                          str(duration), '--json', str(out)], timeout=duration * 10 + 300, check=True)
                r = json.loads(out.read_text())
                runs[side.name].append(r)
                print(f'round {i + 1}/{rounds} {side.name}: {r["status"]}, loop CPU '
                      f'{1e6 * r["cpu_s"]["loop"] / r["steps"]:.0f} us/step, late {r["late_steps"]}, '
                      f'lost {r["lost_messages"]}, p99 {r["period_p99_ms"]:.3f} ms'
                      + ''.join(f'; {w}' for w in r['warnings'] if 'thread of its own' in w or 'not returned' in w),
                      file=sys.stderr, flush=True)
    print(f'machine: {os.cpu_count()} cores, {platform.machine()}, Python {platform.python_version()}; default '
          f'launch (grouped), default case (built-in motion, NDE, NSBC, wall clock), {duration:g} s, medians of '
          f'{rounds} runs each, measured in turn')
    print(f'{"":22s}' + ''.join(f'{s.name:>22s}' for s in sides) + f'{"ratio":>8s}')
    table = {}
    for name, get, fmt in BASELINE_ROWS:
        values = [median([get(r) for r in runs[s.name]]) for s in sides]
        ratio = values[-1] / values[0] if values[0] else float('nan')
        table[name] = {s.name: v for s, v in zip(sides, values)} | {'ratio': ratio}
        print(f'{name:22s}' + ''.join(f'{format(v, fmt):>22s}' for v in values) + f'{ratio:8.2f}')
    if json_path:
        Path(json_path).write_text(json.dumps({'revs': revs, 'rounds': rounds, 'table': table, 'runs': runs},
                                              indent=2))


def compare_controllers(controllers: list[str], rounds: int, duration: float, json_path: str | None) -> None:
    """The default launch with each of ``controllers``, in turn, ``rounds`` runs each; the ratio is each one's
    figure over the first's."""
    from baseline import median
    runs: dict[str, list[dict]] = {c: [] for c in controllers}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(rounds):
            for j, controller in enumerate(controllers):
                r = measure('grouped', duration, Path(tmp) / f'{i}-{j}', controller)
                runs[controller].append(r)
                print(f'round {i + 1}/{rounds} {Path(controller).name}: {r["status"]}, loop CPU '
                      f'{1e6 * r["cpu_s"]["loop"] / r["steps"]:.0f} us/step, late {r["late_steps"]}, '
                      f'lost {r["lost_messages"]}, p99 {r["period_p99_ms"]:.3f} ms'
                      + ''.join(f'; {w}' for w in r['warnings'] if 'thread of its own' in w or 'not returned' in w),
                      file=sys.stderr, flush=True)
    print(f'machine: {os.cpu_count()} cores, {platform.machine()}, Python {platform.python_version()}; default '
          f'launch (grouped), default case (built-in motion, NDE, wall clock), {duration:g} s, medians of {rounds} '
          f'runs each, measured in turn')
    names = [Path(c).name for c in controllers]
    print(f'{"":22s}' + ''.join(f'{n:>22s}' for n in names) + ''.join(f'{"ratio " + str(k + 2):>9s}'
                                                                       for k in range(len(names) - 1)))
    table = {}
    # a plug-in controller runs in a process of its own in the grouped launch (registry.PLUGIN_GROUPS)
    rows = BASELINE_ROWS[:1] + [('controller CPU us/step', lambda r: 1e6 * r['cpu_s'].get('controller', 0.0) /
                                 r['steps'], '.0f'),
                                ('loop + controller', lambda r: 1e6 * (r['cpu_s']['loop'] +
                                                                       r['cpu_s'].get('controller', 0.0)) / r['steps'],
                                 '.0f')] + BASELINE_ROWS[1:]
    for name, get, fmt in rows:
        values = [median([get(r) for r in runs[c]]) for c in controllers]
        ratios = [v / values[0] if values[0] else float('nan') for v in values[1:]]
        table[name] = {c: v for c, v in zip(controllers, values)}
        print(f'{name:22s}' + ''.join(f'{format(v, fmt):>22s}' for v in values) + ''.join(f'{q:9.2f}'
                                                                                         for q in ratios))
    if json_path:
        Path(json_path).write_text(json.dumps({'controllers': controllers, 'rounds': rounds, 'table': table,
                                               'runs': runs}, indent=2))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=20.0, help='seconds per configuration')
    parser.add_argument('--json', help='also write the results here')
    parser.add_argument('--baseline', metavar='REV', nargs='+',
                        help='compare the default launch with these revisions (the ratio: over the first)')
    parser.add_argument('--rounds', type=int, default=3, help='--baseline: runs of each side (default 3)')
    parser.add_argument('--controllers', metavar='NAME|FILE', nargs='+',
                        help='compare the default launch with these controllers (the ratio: over the first)')
    parser.add_argument('--one', metavar='LAUNCH', help=argparse.SUPPRESS)    # one run, for --baseline
    args = parser.parse_args()
    if args.one:
        with tempfile.TemporaryDirectory() as tmp:
            Path(args.json).write_text(json.dumps(measure(args.one, args.duration, Path(tmp) / 'run')))
        return
    if args.baseline:
        compare(args.baseline, args.rounds, args.duration, args.json)
        return
    if args.controllers:
        compare_controllers(args.controllers, args.rounds, args.duration, args.json)
        return
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for launch, executor in CONFIGS:
            os.environ['SHAKE_TABLE_EXECUTOR'] = executor
            results[f'{launch}/{executor}'] = measure(launch, args.duration, Path(tmp) / f'{launch}-{executor}')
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
