"""The default run on a lab PC that is not idle: ``shake-table run`` beside busy processes.

    scripts/bench bench/load.py [--busy 0 1 2 4 8] [--duration 30] [--bound 120] [--json FILE]
    scripts/bench bench/load.py --busy 2 --controllers nsbc examples/controllers/nsbc_plugin.py --runs 5 --duration 20

For each count N, N processes that spin on the CPU at nice 0 (a compile, a browser, another user's job) are
started, then the default run (``shake-table run --duration 30``: the built-in motion, nonlinear structure, NSBC,
grouped launch, wall clock) in a directory of its own; the busy processes are stopped when the run ends. Printed
per run: the exit status and status, late steps, lost messages, the loop period's p99 and the largest period, the
CPU of the loop and metrics processes, and the reason of a run that did not finish. A run that lost data must never
say ``finished``: the line says ``LOST DATA`` if it does. With ``--controllers``, each count runs each controller
(a name or a file) in turn, ``--runs`` times, and a last line per count sums each one's runs side by side;
``external`` is ``--controller external`` answered by ``examples/controllers/external_node.py``, started beside
the run as docs/controllers.md says (on the plant's clock CPU, as the run's context names it); ``external:any`` is
the same node started with ``--cpu any`` (where the scheduler puts it, as a node of another machine or one that
ignores the context's ``cpu`` would run):

    scripts/bench bench/load.py --busy 2 --controllers external external:any --runs 5 --duration 20
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: A process that keeps one core busy until it is stopped (bounded: it ends itself after ``--bound`` seconds).
SPINNER = 'import sys, time\nend = time.monotonic() + float(sys.argv[1])\nwhile time.monotonic() < end:\n    pass\n'


#: ``--controllers external``: the run waits for this node, started beside it as a user would.
EXTERNAL_NODE = ROOT / 'examples' / 'controllers' / 'external_node.py'


def one_run(busy: int, out: Path, duration: float, bound: float, controller: str = 'nsbc') -> dict:
    """The default run (with ``controller``; ``external`` or ``external:any``: answered by the example external
    node, started by hand as docs/controllers.md says) beside ``busy`` spinning processes; its outcome."""
    external_cpu = {'external': 'plant', 'external:any': 'any'}.get(controller)
    spinners = [subprocess.Popen([sys.executable, '-c', SPINNER, str(bound)]) for _ in range(busy)]
    try:
        time.sleep(0.5 if busy else 0.0)          # the load is there before the run starts
        t0 = time.monotonic()
        proc = subprocess.Popen([str(ROOT / 'scripts' / 'shake-table'), 'run', '--duration', f'{duration:g}',
                                 '--controller', 'external' if external_cpu else controller, '--out', str(out)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        node = (subprocess.Popen([sys.executable, str(EXTERNAL_NODE), '--run', str(out), '--wait', '60',
                                  '--cpu', external_cpu], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                if external_cpu else None)
        try:
            _, err = proc.communicate(timeout=bound)
            hung = False
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
            hung = True
        finally:
            if node is not None:
                try:
                    node.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    node.kill()
                    node.wait()
        seconds = time.monotonic() - t0
    finally:
        for p in spinners:
            p.kill()
        for p in spinners:
            p.wait()
    row = {'busy': busy, 'controller': controller, 'exit': proc.returncode, 'hung': hung,
           'seconds': round(seconds, 1)}
    try:
        s = json.loads((out / 'summary.json').read_text())
    except (OSError, ValueError):
        row.update(status='no summary', reason=err.strip().splitlines()[-1:] if err else '')
        return row
    timing = s.get('loop_timing') or {}
    row.update(status=s.get('status'), late=s.get('late_steps'), lost=s.get('lost_messages'),
               p99_ms=timing.get('period_p99_ms', s.get('period_p99_ms')),
               max_ms=timing.get('period_max_ms', s.get('period_max_ms')),
               cpu_s=s.get('cpu_s'), reason=s.get('reason', ''), steps=s.get('steps'))
    # a controller of the user's that left the plant's thread says so in the summary (nsbc_controller.node)
    moved = [w for w in s.get('warnings', []) if 'thread of its own' in w or 'has not returned' in w]
    if moved:
        row['reason'] = '; '.join([row['reason']] + moved)
    return row


def _fmt(value, spec: str = '') -> str:
    return '-' if value is None else format(value, spec)


def main(argv: list[str] | None = None) -> int:
    """Run the series and print it."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--busy', type=int, nargs='+', default=[0, 1, 2, 4, 8],
                        help='counts of busy processes, one run each (default 0 1 2 4 8)')
    parser.add_argument('--duration', type=float, default=30.0, help='seconds of the run (default 30)')
    parser.add_argument('--bound', type=float, default=150.0, help='seconds a run may take (default 150)')
    parser.add_argument('--json', metavar='FILE', help='also write the rows as JSON')
    parser.add_argument('--controllers', nargs='+', default=['nsbc'], metavar='NAME|FILE',
                        help='the controllers to run, in turn at each count (default: nsbc)')
    parser.add_argument('--runs', type=int, default=1, help='runs of each controller at each count (default 1)')
    args = parser.parse_args(argv)
    print(f'{os.uname().nodename}, {os.cpu_count()} CPUs, Python {sys.version.split()[0]}; the default run '
          f'--duration {args.duration:g} beside busy processes at nice 0', flush=True)
    print(f"{'busy':>4}  {'controller':<16} {'exit':>4}  {'status':<10} {'late':>6} {'lost':>6} {'p99 ms':>7} "
          f"{'max ms':>7} {'loop CPU':>8} {'metrics CPU':>11}  reason", flush=True)
    rows = []
    runs = [(busy, c) for busy in args.busy for _ in range(args.runs) for c in args.controllers]
    with tempfile.TemporaryDirectory() as d:
        for i, (busy, controller) in enumerate(runs):
            row = one_run(busy, Path(d) / f'run{i}-busy{busy}', args.duration, args.bound, controller)
            rows.append(row)
            cpu = row.get('cpu_s') or {}
            lost_data = row.get('status') == 'finished' and (row.get('lost') or 0) > 0
            print(f"{busy:>4}  {Path(controller).name:<16} {row['exit']:>4}  {str(row.get('status')):<10} "
                  f"{_fmt(row.get('late')):>6} "
                  f"{_fmt(row.get('lost')):>6} {_fmt(row.get('p99_ms'), '.2f'):>7} {_fmt(row.get('max_ms'), '.1f'):>7} "
                  f"{_fmt(cpu.get('loop'), '.1f'):>8} {_fmt(cpu.get('metrics'), '.1f'):>11}  "
                  f"{'LOST DATA ' if lost_data else ''}{'HUNG ' if row['hung'] else ''}{row.get('reason') or ''}",
                  flush=True)
    for busy in args.busy:
        cells = []
        for c in args.controllers:
            mine = [r for r in rows if r['busy'] == busy and r['controller'] == c]
            late = sum(r.get('late') or 0 for r in mine)
            steps = sum(r.get('steps') or 0 for r in mine)
            cells.append(f"{Path(c).name}: {sum(r.get('status') == 'finished' for r in mine)}/{len(mine)} finished, "
                         f"{late} late of {steps} steps ({100 * late / max(steps, 1):.3f} %), "
                         f"{sum(r.get('lost') or 0 for r in mine)} lost")
        print(f'busy {busy}: ' + '; '.join(cells))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2, default=str))
    return 0

if __name__ == '__main__':
    sys.exit(main())
