"""Campaign (not a test): the nine cases of paper Table 1 run as NDE on the wall-clock graph (paper Table 2).

    scripts/bench bench/table2_nde.py [--launch grouped|composed|processes] [--out DIR]

JMA Kobe NS from ../shared, 0-40 s, amplitudes 50/80/100 %, linear IBC, nonlinear IBC, nonlinear NSBC, NDE
mode, the graph's equivalent table, no added measurement noise (the paper's NDE had the real sensors' noise
only; the simulated table here has none). Prints one JSON line per case and the table in markdown.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from shake_table_experiment.case import Case
from shake_table_launch.launch import run_graph

from shake_table_studies.campaign import kobe_ns_path
from shake_table_paper.results import TABLE2 as PAPER_TABLE2

KOBE = kobe_ns_path()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--launch', choices=('grouped', 'composed', 'processes'), default='grouped')
    parser.add_argument('--out', default='runs/table2')
    args = parser.parse_args()
    rows = []
    for (amp, structure, controller), paper in PAPER_TABLE2.items():
        case = Case(record=str(KOBE), amplitude=amp, structure=structure, controller=controller, mode='nde',
                    window=(0.0, 40.0), noise=None)
        out = Path(args.out) / f'{int(amp * 100)}-{structure}-{controller}'
        s = run_graph(case, out, clock='wall', launch=args.launch).summary
        row = {'amplitude': amp, 'structure': structure, 'controller': controller, 'S_f': s['S_f'],
               'S_t': s['S_t'], 'paper_S_f': paper[0], 'paper_S_t': paper[1], 'late_steps': s['late_steps'],
               'answered_within_tick': s['answered_within_tick'], 'mean_rate_hz': s['mean_rate_hz'],
               'lost_messages': s['lost_messages'], 'status': s['status']}
        rows.append(row)
        print(json.dumps(row), flush=True)
    print('| amp | case | paper S_f / S_t | here S_f / S_t | late steps | rate [Hz] |')
    print('|---|---|---|---|---|---|')
    for r in rows:
        print(f"| {int(r['amplitude'] * 100)} % | {r['structure']} {r['controller'].upper()} | "
              f"{r['paper_S_f']:.2f} / {r['paper_S_t']:.2f} | {r['S_f']:.2f} / {r['S_t']:.2f} | "
              f"{r['late_steps']} | {r['mean_rate_hz']:.2f} |")


if __name__ == '__main__':
    main()
