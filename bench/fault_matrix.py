"""The fault matrix of docs/reliability.md: inject each fault, report what the graph did (a benchmark, not a test).

    scripts/bench bench/fault_matrix.py [--json FILE]

Runs the faults of test/test_faults.py once each (built-in motion, 50 %, NDE, nonlinear NSBC) and prints one
markdown row per fault: the clock, the status and reason, the step that tripped, the plant's exit code, the
messages in the bag and those missing before the trip, the peak table displacement, and the wall time.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))

import numpy as np  # noqa: E402

from fault_nodes import (DelayedStructure, JumpController, NaNStructure, ProcessGraph, run_composed,  # noqa: E402
                         write_params)
from metrics.analysis import read_run  # noqa: E402
from shake_table_bringup.case import Case  # noqa: E402
from shake_table_bringup.launch import summarize_run  # noqa: E402

CASE = Case(mode='nde', window=(0.0, 6.0), amplitude=0.5)


def _row(name: str, clock: str, codes: dict, summary: dict, bag: Path, seconds: float) -> dict:
    run = read_run(bag)
    state = run.topics.get('/table/state')
    peak = float(np.nanmax(np.abs(state.fields['displacement']))) if state is not None else float('nan')
    plant = codes.get('table_plant', codes.get('loop'))
    return {'fault': name, 'clock': clock, 'status': summary['status'], 'reason': summary['reason'],
            'trip_step': summary.get('steps'), 'plant_exit': plant, 'exit_codes': codes,
            'bag_messages': sum(run.message_counts.values()), 'lost_before_trip': summary.get('lost_by_topic'),
            'ramp_states': int(np.nansum(state.fields['interlocked'])) if state is not None else 0,
            'peak_displacement_mm': peak * 1e3, 'wall_s': seconds}


def _composed(name, clock, steps, tmp, **kwargs) -> dict:
    t0 = time.monotonic()
    out = tmp / name
    codes, s = run_composed(kwargs.pop('case', CASE), clock, steps, out, **kwargs)
    return _row(name, clock, codes, s, out / 'bag', time.monotonic() - t0)


def _killed(name, victim, sig, tmp, at_step=1000, watchdog=50) -> dict:
    t0 = time.monotonic()
    out = tmp / name
    graph = ProcessGraph(write_params(CASE, 'wall', 6000, out, {'table_plant': {'watchdog_steps': watchdog}}))
    graph.wait_for_step(at_step)
    graph.signal(victim, sig)
    codes = graph.wait()
    s = summarize_run(out / 'bag', codes)
    return _row(name, 'wall', codes, s, out / 'bag', time.monotonic() - t0)


def main(argv: list[str] | None = None) -> int:
    """Run the matrix and print it."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--json', metavar='FILE', help='also write the rows as JSON')
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        rows.append(_composed('NaN disturbance at step 2000', 'lockstep', 6000, tmp, faulty={
            'numerical_structure': NaNStructure}, overrides={'numerical_structure': {'fault_step': 2000}}))
        rows.append(_composed('command +0.5 m at step 2500', 'lockstep', 6000, tmp, faulty={
            'nsbc_controller': JumpController}, overrides={'nsbc_controller': {'fault_step': 2500}}))
        rows.append(_composed('wrong-sign NSBC feedback (gain -2)', 'lockstep', 20000, tmp,
                              case=Case(mode='nde', window=(0.0, 20.0), amplitude=0.5),
                              overrides={'nsbc_controller': {'feedback_gain': -2.0}}))
        rows.append(_composed('structure stalls 30 steps at 1000', 'wall', 3000, tmp, faulty={
            'numerical_structure': DelayedStructure}, overrides={'numerical_structure': {
                'fault_step': 1000, 'fault_delay_steps': 30}}))
        rows.append(_composed('structure stalls 5 steps at 1000', 'wall', 3000, tmp, faulty={
            'numerical_structure': DelayedStructure}, overrides={'numerical_structure': {
                'fault_step': 1000, 'fault_delay_steps': 5}}))
        rows.append(_composed('structure silent from step 3000', 'lockstep', 6000, tmp, faulty={
            'numerical_structure': DelayedStructure}, overrides={
                'numerical_structure': {'fault_step': 3000, 'fault_delay_steps': 10**6},
                'table_plant': {'answer_timeout': 1.0}}))
        rows.append(_killed('structure SIGKILL', 'numerical_structure', signal.SIGKILL, tmp))
        rows.append(_killed('controller SIGTERM', 'nsbc_controller', signal.SIGTERM, tmp))
        rows.append(_killed('recorder SIGKILL', 'recorder', signal.SIGKILL, tmp, at_step=2000, watchdog=500))
    print('| fault | clock | status | reason | trip step | plant exit | bag messages | missing before trip | '
          'ramp states | peak |y0| |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    for r in rows:
        missing = {k.rsplit('/', 1)[-1]: v for k, v in (r['lost_before_trip'] or {}).items() if v}
        print(f"| {r['fault']} | {r['clock']} | {r['status']} | {r['reason']} | {r['trip_step']} | "
              f"{r['plant_exit']} | {r['bag_messages']} | {missing or 0} | {r['ramp_states']} | "
              f"{r['peak_displacement_mm']:.1f} mm |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2, default=str))
    return 0


if __name__ == '__main__':
    sys.exit(main())
