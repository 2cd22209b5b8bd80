"""Benchmark (not a test): what the live view costs the 1 kHz loop, and a client that stops reading.

    scripts/bench bench/live_cost.py [--duration S] [--repeat N]

The default run (built-in motion, nonlinear structure, NSBC, NDE, wall clock, grouped launch) three ways,
interleaved ``--repeat`` times: without ``--live``; with ``--live`` and a client that reads everything; with
``--live`` and a client that stops reading for 10 s after its first 100 messages (with a 4 KiB socket
receive buffer, so that the server's per-client queue, not the kernel, takes what it leaves unread). Prints per way the medians of
late steps, lost messages, period p99, periods over 2 ms and the loop and metrics processes' CPU per step (from
``summary.json``), what the clients received, and the machine's Python speed before and after.
"""

from __future__ import annotations

import argparse
import json
import socket
import statistics
import tempfile
from pathlib import Path

from metrics.live_client import LiveClient
from platform_probe import speed
from shake_table_experiment.case import Case
from shake_table_launch.launch import run_graph

WAYS = ('without --live', '--live, a client reading', '--live, a client stalled 10 s')


def _port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def one(way: str, out: Path, duration: float) -> dict:
    """One run of ``way``: its summary figures and what the client got."""
    live = None if way == WAYS[0] else _port()
    client = None
    if live is not None:
        stalled = way == WAYS[2]
        client = LiveClient(live, pause_after=100 if stalled else None, pause_s=10.0,
                            receive_buffer=4096 if stalled else None)
    s = run_graph(Case(mode='nde', window=(0.0, duration)), out, clock='wall', launch='grouped', live=live).summary
    received = None
    if client is not None:
        got = client.wait_closed(30.0)
        received = len(got.messages.get('/table/state', []))
    steps = max(1, s['steps'])
    return {'status': s['status'], 'late_steps': s['late_steps'], 'lost_messages': s['lost_messages'],
            'period_p99_ms': s['period_p99_ms'], 'periods_over_2ms': s['periods_over_2ms'],
            'loop_cpu_us_per_step': 1e6 * s['cpu_s']['loop'] / steps,
            'metrics_cpu_us_per_step': 1e6 * s['cpu_s']['metrics'] / steps, 'states_received': received}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=30.0, help='seconds of each run (default 30)')
    parser.add_argument('--repeat', type=int, default=2, help='runs per way, interleaved (default 2)')
    args = parser.parse_args()
    print(f"python speed before: {speed()['loop_ns_per_iteration']:.1f} ns/iteration")
    runs: dict[str, list[dict]] = {w: [] for w in WAYS}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            for j, way in enumerate(WAYS):
                runs[way].append(one(way, Path(tmp) / f'{i}-{j}', args.duration))
                print(f'  {way:32s} run {i + 1}: {json.dumps(runs[way][-1])}', flush=True)
    print(f"python speed after:  {speed()['loop_ns_per_iteration']:.1f} ns/iteration")
    keys = ('late_steps', 'lost_messages', 'period_p99_ms', 'periods_over_2ms', 'loop_cpu_us_per_step',
            'metrics_cpu_us_per_step')
    print(f'{"":32s} ' + ' '.join(f'{k:>22s}' for k in keys) + '   (medians)')
    for way, rs in runs.items():
        print(f'{way:32s} ' + ' '.join(f'{statistics.median(r[k] for r in rs):22.3f}' for k in keys))


if __name__ == '__main__':
    main()
