"""The fault matrix of docs/reliability.md: inject each fault, report what the graph did (a benchmark, not a test).

    scripts/bench bench/fault_matrix.py [--json FILE]

Runs the faults of test/test_faults.py once each (built-in motion, 50 %, NDE, nonlinear NSBC) and prints one
markdown row per fault: the clock, the status and reason, the step that tripped, the plant's exit code, the
messages in the bag and those missing before the trip, the peak table displacement, and the wall time.

Then the faults of test/test_supervision.py, through ``shake-table run`` with faults injected into its node
processes (test/fault_injection): one row each with the status, the reason, the exit status and how long the run
took to end after the fault (or after it began, for faults at start-up).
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

from fault_nodes import (DelayedStructure, JumpController, NaNStructure, ProcessGraph, Run,  # noqa: E402
                         run_composed, wait_for_status, write_params)
from metrics.analysis import read_run  # noqa: E402
from shake_table_experiment.case import Case  # noqa: E402
from shake_table_launch.run_summary import summarize_run  # noqa: E402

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


def _launched(name: str, tmp: Path, args: list[str], fault: str | None = None, signal_at=None,
              second: list[str] | None = None) -> dict:
    """One ``shake-table run`` with an injected fault; ``signal_at(run)`` sends a signal and returns its time;
    ``second`` starts a second run on the same domain once the first is running (that second run is reported)."""
    out = tmp / name.replace(' ', '_')
    run = Run(out, *args, fault=fault)
    t_fault = run.t0
    if signal_at is not None:
        t_fault = signal_at(run)
    if second is not None:
        wait_for_status(lambda m: m.state == 1, 60.0)
        first, run = run, Run(tmp / (out.name + '-second'), *second)
        t_fault = run.t0
    code = run.wait(240)
    if second is not None:
        first.wait(240)
    try:
        s = run.summary
    except FileNotFoundError:                # refused before anything was written: the reason is its one line
        s = {'status': 'refused, nothing written', 'reason': run.output.splitlines()[-1].split('error: ', 1)[-1]}
    return {'fault': name, 'args': ' '.join(args + (second or [])), 'status': s['status'], 'reason': s['reason'],
            'exit_code': code, 'to_end_s': run.ended - t_fault, 'warnings': s.get('warnings', []),
            'lost': s.get('lost_messages')}


def _sigint_when_waiting(run: Run) -> float:
    wait_for_status(lambda m: m.state == 0, 60.0)
    run.proc.send_signal(signal.SIGINT)
    return time.monotonic()


def _bounds(tmp: Path) -> list[dict]:
    lockstep = ['--clock', 'lockstep', '--duration', '2']
    return [
        _launched('loop process dies at start-up', tmp, lockstep, 'die-at-start:table_plant'),
        _launched('recorder hangs in its shutdown', tmp, lockstep + ['--launch', 'processes'],
                  'hang-in-shutdown:recorder'),
        _launched('scorer never exits', tmp, lockstep + ['--launch', 'processes'], 'never-done:scorer'),
        _launched('SIGINT while the plant waits for a peer', tmp, ['--launch', 'processes', '--duration', '5'],
                  'slow-import:nsbc_controller', signal_at=_sigint_when_waiting),
        _launched('a second run while one runs', tmp, ['--duration', '10'],
                  second=['--clock', 'lockstep', '--duration', '3']),
        _launched('recorder slower than lockstep', tmp, ['--clock', 'lockstep', '--duration', '6'],
                  'slow-recorder:recorder'),
    ]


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
        bounds = _bounds(tmp)
    print('| fault | clock | status | reason | trip step | plant exit | bag messages | missing before trip | '
          'ramp states | peak |y0| |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    for r in rows:
        missing = {k.rsplit('/', 1)[-1]: v for k, v in (r['lost_before_trip'] or {}).items() if v}
        print(f"| {r['fault']} | {r['clock']} | {r['status']} | {r['reason']} | {r['trip_step']} | "
              f"{r['plant_exit']} | {r['bag_messages']} | {missing or 0} | {r['ramp_states']} | "
              f"{r['peak_displacement_mm']:.1f} mm |")
    print()
    print('| fault (shake-table run) | status | reason | exit | seconds to the end |')
    print('|---|---|---|---|---|')
    for r in bounds:
        print(f"| {r['fault']} | {r['status']} | {r['reason']} | {r['exit_code']} | {r['to_end_s']:.1f} |")
    if args.json:
        Path(args.json).write_text(json.dumps({'faults': rows, 'bounds': bounds}, indent=2, default=str))
    return 0


if __name__ == '__main__':
    sys.exit(main())
