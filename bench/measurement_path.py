"""Benchmark (not a test): the controller's own measurement path and the disturbance's latency (issue 39, item 4).

    scripts/bench bench/measurement_path.py [--table-model FILE] [--jobs 2]

On the physical table model (default the shipped example), offline (``simulate``, the graph's loop), the paper's
Table 2 NSBC and nonlinear IBC cells (NDE, JMA Kobe NS 0-40 s at 50/80/100 %) and the Table 3 NSBC cells (the
table carrying the steel structure, mounted; 80 % with the feedback bound at 0.12 m, docs/fidelity.md), with:

* ``sensors``: the model as its file has it (the controller reads the sensors);
* ``acc 10 steps late``: ``controller_path.acceleration_latency_steps: 10``, the acceleration the controller reads
  ten steps later than the scored sensor and the structure read it;
* ``acc low-pass 12 Hz``: ``controller_path.acceleration_lowpass_hz: 12``;
* ``u_d 1 / 5 / 10 steps late``: ``disturbance_path.latency_steps``, the NDE's disturbance entering the table
  later than the command.

It prints S_f / S_t per cell beside the paper's. docs/fidelity.md ("What the paper's data can and cannot
determine") quotes its output.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))
from table_fidelity import DEFAULT_MODEL  # noqa: E402

AMPLITUDES = (0.5, 0.8, 1.0)


def variants(model) -> dict[str, object]:
    """Name -> table model."""
    from table_plant.physical import ControllerPath, DisturbancePath
    out: dict[str, object] = {'sensors': model}
    out['acc 10 steps late'] = replace(model, controller_path=ControllerPath(enabled=True,
                                                                             acceleration_latency_steps=10))
    out['acc low-pass 12 Hz'] = replace(model, controller_path=ControllerPath(enabled=True,
                                                                              acceleration_lowpass_hz=12.0))
    for steps in (1, 5, 10):
        out[f'u_d {steps} steps late'] = replace(model, disturbance_path=DisturbancePath(enabled=True,
                                                                                         latency_steps=steps))
    return out


def cells(record: str) -> list[tuple[str, object]]:
    """(label, case without its table model): Table 2 nonlinear IBC and NSBC, Table 3 NSBC."""
    from shake_table_experiment.case import Case
    from shake_table_studies.campaign import paper_matrix
    out = []
    for controller in ('ibc', 'nsbc'):
        for a in AMPLITUDES:
            out.append((f'T2 {a:.0%} {controller}', Case(mode='nde', record=record, amplitude=a, window=(0.0, 40.0),
                                                          structure='nonlinear', controller=controller, noise=None)))
    for item in paper_matrix('table3', record):
        if item.case.controller == 'nsbc':
            case = item.case
            if case.amplitude == 0.8:           # the stable case the 50 mm bound refuses (docs/fidelity.md)
                case = replace(case, safety=case.safety.with_limit('feedback', 0.12))
            out.append((f'T3 {case.amplitude:.0%} nsbc', case))
    return out


def one(job) -> tuple[str, str, float, float, str, float]:
    """One cell on one variant: (variant, cell, S_f, S_t, status (with the reason of an abort), wall)."""
    from shake_table_experiment.simulation import simulate
    name, label, case = job
    t0 = time.perf_counter()
    r = simulate(case)
    s_f, s_t = (r.scores.s_f, r.scores.s_t) if r.scores is not None else (float('nan'), float('nan'))
    status = r.status if r.status == 'finished' else f'{r.status}: {r.reason}'
    return name, label, s_f, s_t, status, time.perf_counter() - t0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--table-model', default=str(DEFAULT_MODEL), help='the model (default the shipped example)')
    p.add_argument('--jobs', type=int, default=2, help='worker processes (default 2)')
    args = p.parse_args()
    from shake_table_paper.results import TABLE2, TABLE3
    from shake_table_studies.campaign import kobe_record
    from table_plant.physical import read_table_model
    record = kobe_record(None)
    model = read_table_model(args.table_model)
    chosen = variants(model)
    jobs = [(name, label, replace(case, table_model=m, noise=None)) for name, m in chosen.items()
            for label, case in cells(record)]
    got: dict[tuple[str, str], tuple[float, float, str]] = {}
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        for k, (name, label, s_f, s_t, status, wall) in enumerate(pool.map(one, jobs), 1):
            got[name, label] = (s_f, s_t, status)
            print(f'[{k}/{len(jobs)}] {name:20s} {label:14s} {s_f:6.2f} / {s_t:6.2f} {status} ({wall:.1f} s)',
                  flush=True)
    labels = [label for label, _ in cells(record)]
    paper = {}
    for label in labels:
        table, amp, controller = label.split()
        a = float(amp.rstrip('%')) / 100
        paper[label] = (TABLE2[(a, 'nonlinear', controller)] if table == 'T2' else TABLE3[(a, 'actual', controller)])
    print(f'\n{len(jobs)} runs in {time.perf_counter() - t0:.0f} s; S_f / S_t\n')
    print('| variant | ' + ' | '.join(labels) + ' |')
    print('|---' * (len(labels) + 1) + '|')
    print('| the paper | ' + ' | '.join(f'{paper[c][0]:.2f}/{paper[c][1]:.2f}' for c in labels) + ' |')
    for name in chosen:
        row = []
        for c in labels:
            s_f, s_t, status = got[name, c]
            row.append(f'{s_f:.2f}/{s_t:.2f}' if status == 'finished' else status.split(':')[0])
        print(f'| {name} | ' + ' | '.join(row) + ' |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
