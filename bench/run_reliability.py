"""Consecutive ``shake-table run`` runs: does every one end by itself, in time, with nothing missing from its bag?

    scripts/bench bench/run_reliability.py [--runs 20] [--bound 60] [--kinds processes,lockstep] [--json FILE]

The two kinds of issue 14 (the JMA Kobe NS record at 80 %, nonlinear structure):

``processes``
    ``--clock wall --launch processes --duration 20``, NSBC (one process per node, the launch whose recorder
    once did not exit after finalising its bag);
``lockstep``
    ``--clock lockstep --duration 5 --controller ibc --window 0 40`` (grouped: the launch that lost 93 messages
    when lockstep outran the recorder).

Each run is given ``--bound`` seconds; one that has not ended by then is killed and counted as hung. Printed per
run: exit status, status, seconds to the end, messages missing from the bag, late steps; then the tally per kind.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from shake_table_studies.campaign import kobe_ns_path

ROOT = Path(__file__).resolve().parents[1]
KOBE = kobe_ns_path(ROOT)
KINDS = {
    'processes': ['--record', str(KOBE), '--amplitude', '0.8', '--structure', 'nonlinear', '--controller', 'nsbc',
                  '--clock', 'wall', '--launch', 'processes', '--duration', '20'],
    'lockstep': ['--clock', 'lockstep', '--duration', '5', '--record', str(KOBE), '--amplitude', '0.8',
                 '--controller', 'ibc', '--window', '0', '40'],
}


def one_run(kind: str, out: Path, bound: float) -> dict:
    """One run of ``kind``; its outcome."""
    t0 = time.monotonic()
    proc = subprocess.Popen([str(ROOT / 'scripts' / 'shake-table'), 'run', *KINDS[kind], '--out', str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        code = proc.wait(timeout=bound)
        hung = False
    except subprocess.TimeoutExpired:
        proc.kill()
        code = proc.wait()
        hung = True
    seconds = time.monotonic() - t0
    row = {'kind': kind, 'exit': code, 'hung': hung, 'seconds': seconds}
    try:
        s = json.loads((out / 'summary.json').read_text())
    except (OSError, ValueError):
        row.update(status='no summary', lost=None, late=None, reason='')
    else:
        row.update(status=s.get('status'), lost=s.get('lost_messages'), late=s.get('late_steps'),
                   reason=s.get('reason', ''), stopped=s.get('stopped_by_launcher'))
    return row


def main(argv: list[str] | None = None) -> int:
    """Run the series and print it."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--runs', type=int, default=20, help='runs of each kind (default 20)')
    parser.add_argument('--bound', type=float, default=60.0, help='seconds a run may take (default 60)')
    parser.add_argument('--kinds', default='processes,lockstep', help='comma-separated kinds (default both)')
    parser.add_argument('--json', metavar='FILE', help='also write the rows as JSON')
    args = parser.parse_args(argv)
    if not KOBE.is_file():
        print(f'run_reliability: the JMA Kobe record is not at {KOBE}', file=sys.stderr)
        return 2
    rows = []
    print(f'{os.uname().nodename}, {os.cpu_count()} CPUs; {args.runs} runs of each kind, bound {args.bound:g} s')
    with tempfile.TemporaryDirectory() as d:
        for kind in args.kinds.split(','):
            for i in range(args.runs):
                row = one_run(kind, Path(d) / f'{kind}-{i}', args.bound)
                rows.append(row)
                print(f"{kind:9s} {i + 1:2d}: exit {row['exit']:3d} {row['status']:10s} {row['seconds']:5.1f} s, "
                      f"missing {row['lost']}, late steps {row['late']}"
                      + (' HUNG' if row['hung'] else '') + (f" - {row['reason']}" if row['status'] != 'finished'
                                                             else ''), flush=True)
    print()
    print('| kind | runs | ended by themselves within the bound | finished | messages missing (sum) | '
          'seconds to the end: median / max |')
    print('|---|---|---|---|---|---|')
    for kind in args.kinds.split(','):
        mine = [r for r in rows if r['kind'] == kind]
        seconds = [r['seconds'] for r in mine]
        print(f"| {kind} | {len(mine)} | {sum(not r['hung'] for r in mine)} | "
              f"{sum(r['status'] == 'finished' for r in mine)} | {sum(r['lost'] or 0 for r in mine)} | "
              f"{statistics.median(seconds):.1f} / {max(seconds):.1f} |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0 if all(not r['hung'] and r['lost'] == 0 for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
