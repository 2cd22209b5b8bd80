"""Benchmark (not a test): what recording a structure's storeys costs the 1 kHz loop.

    scripts/bench bench/storey_cost.py [--duration S] [--repeat N]

NDE wall-clock runs (the default grouped launch) of shear3.yaml, NSBC, JMA Kobe NS at 80 % (the built-in motion
without ../shared), with the storey response (``/structure/storeys``) published every step, every 10th step (the
default) and never, the settings taken in turn (interleaved) ``--repeat`` times. Prints, per setting, the medians
of the loop process's CPU per step, late steps, lost messages and period p99 (from ``summary.json``), and the
machine's Python speed before and after.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from dataclasses import replace
from pathlib import Path

from platform_probe import speed
from shake_table_studies.campaign import kobe_ns_path
from shake_table_experiment.case import Case, with_structure_model
from shake_table_launch.launch import run_graph

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = {'every step': 1, 'every 10th step (default)': 10, 'never': 0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=20.0, help='seconds of each run (default 20)')
    parser.add_argument('--repeat', type=int, default=2, help='runs per setting, interleaved (default 2)')
    args = parser.parse_args()
    kobe = kobe_ns_path()
    base = with_structure_model(Case(record=str(kobe) if kobe.is_file() else None, amplitude=0.8,
                                     window=(0.0, args.duration), mode='nde'),
                                ROOT / 'examples' / 'structures' / 'shear3.yaml')
    print(f"python speed before: {speed()['loop_ns_per_iteration']:.1f} ns/iteration")
    runs: dict[str, list[dict]] = {name: [] for name in SETTINGS}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            for name, every in SETTINGS.items():
                out = Path(tmp) / f'{every}-{i}'
                s = run_graph(replace(base, storey_every=every), out, clock='wall', launch='grouped').summary
                runs[name].append({'cpu_us_per_step': 1e6 * s['cpu_s']['loop'] / max(1, s['steps']),
                                   'late_steps': s['late_steps'], 'lost_messages': s['lost_messages'],
                                   'period_p99_ms': s['period_p99_ms'], 'status': s['status']})
                print(f'  {name:28s} run {i + 1}: {json.dumps(runs[name][-1])}', flush=True)
    print(f"python speed after:  {speed()['loop_ns_per_iteration']:.1f} ns/iteration")
    print(f'{"storeys published":28s} {"loop CPU us/step":>17s} {"late":>5s} {"lost":>5s} {"p99 ms":>7s}   (medians)')
    for name, rs in runs.items():
        med = {k: statistics.median(r[k] for r in rs) for k in ('cpu_us_per_step', 'late_steps', 'lost_messages',
                                                                 'period_p99_ms')}
        print(f'{name:28s} {med["cpu_us_per_step"]:17.0f} {med["late_steps"]:5.0f} {med["lost_messages"]:5.0f} '
              f'{med["period_p99_ms"]:7.3f}')


if __name__ == '__main__':
    main()
