"""Benchmark (not a test): per-hop latency and late steps of the 1 kHz graph across a link, beside one host.

    scripts/bench bench/two_hosts.py [--rounds N] [--duration S] [--external NODE[,NODE]] [--controller-external]

Each round runs, in turn, the default NDE case on the wall clock with the nodes of ``--external`` (and the example
external controller with ``--controller-external``) started by the printed command

* ``shm``: on the same host as the run, Fast DDS's defaults (shared memory between processes),
* ``loopback``: on the same host, UDP only (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``), and
* ``link``: on test host a while the run is on test host b (two network namespaces joined by a veth pair:
  ``test/hosts.py``; every message crosses the link as UDP).

It prints each run's hop latencies (answer stamp minus state stamp, p50/p99/max), late steps, lost messages and
status, then the medians per side. Needs root (network namespaces). The veth link has no wire: its latency is the
kernel's network path, the least any real link adds; docs/network.md says what a lab network adds to it.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))

from external_runs import external_controller, finish, printed_commands, start_node, start_run  # noqa: E402
from hosts import TwoHosts, unavailable  # noqa: E402

NETWORK = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}
KEYS = ('hop_structure_p50_ms', 'hop_structure_p99_ms', 'hop_structure_max_ms', 'hop_controller_p50_ms',
        'hop_controller_p99_ms', 'hop_controller_max_ms', 'late_steps', 'lost_messages', 'period_p99_ms')


#: The sides measured: where the hand-started nodes are, and what the processes are given.
SIDES = {'shm': 'one host, Fast DDS defaults (shared memory between processes)',
         'loopback': 'one host, UDP only (FASTDDS_BUILTIN_TRANSPORTS=UDPv4: the loopback interface)',
         'link': 'the nodes on test host a, the run on test host b (UDP across the veth link)'}


def one_run(out: Path, duration: float, external: str, own_controller: bool, side: str) -> dict:
    """One wall-clock run on ``side`` (:data:`SIDES`)."""
    if side == 'link':
        with TwoHosts() as hosts:
            return _run(out, duration, external, own_controller, lambda argv: hosts.command('b', argv, NETWORK),
                        lambda argv: hosts.command('a', argv, NETWORK))
    env = ['env', 'FASTDDS_BUILTIN_TRANSPORTS=UDPv4'] if side == 'loopback' else []
    return _run(out, duration, external, own_controller, lambda argv: [*env, *argv], lambda argv: [*env, *argv])


def _run(out: Path, duration: float, external: str, own_controller: bool, run_on, nodes_on) -> dict:
    args = ['--duration', str(duration), '--external', external]
    if own_controller:
        args += ['--controller', 'external']
    run = start_run(args, out, run_on)
    count = len([n for n in external.split(',') if n not in ('controller', 'nsbc_controller') or not own_controller])
    nodes = [start_node(cmd, out.with_name(out.name + f'.node{i}.log'), nodes_on)
             for i, cmd in enumerate(printed_commands(run, out, count))]
    if own_controller:
        nodes.append(external_controller(out, nodes_on))
    return finish(run, out, nodes, timeout=duration + 180)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--rounds', type=int, default=3, help='runs per side (default 3)')
    p.add_argument('--duration', type=float, default=20.0, help='seconds of reference per run (default 20)')
    p.add_argument('--external', default='structure',
                   help='the nodes started by hand, as run --external takes them (default structure)')
    p.add_argument('--controller-external', action='store_true',
                   help='the example external controller node too (run --controller external)')
    args = p.parse_args()
    reason = unavailable()
    if reason:
        print(f'two_hosts: {reason}', file=sys.stderr)
        return 2
    results: dict[str, list[dict]] = {side: [] for side in SIDES}
    with tempfile.TemporaryDirectory(prefix='two-hosts-') as tmp:
        for k in range(args.rounds):
            for side in results:
                out = Path(tmp) / f'{side}-{k}'
                s = one_run(out, args.duration, args.external, args.controller_external, side)
                results[side].append(s)
                values = ' '.join(f'{key}={s.get(key)!r:.8}' for key in KEYS)
                why = '' if s['status'] == 'finished' else f' ({s.get("reason")})'
                print(f'round {k + 1} {side:8s} {s["status"]:9s} {values}{why}', flush=True)
    print(f'\nmedians of {args.rounds} runs of {args.duration:g} s (external: {args.external}'
          f'{", the example controller" if args.controller_external else ""}):')
    for side, text in SIDES.items():
        print(f'  {side}: {text}')
    print(f'{"":10s}' + ''.join(f'{key:>24s}' for key in KEYS))
    for side, runs in results.items():
        cells = []
        for key in KEYS:
            values = [r[key] for r in runs if isinstance(r.get(key), (int, float))]
            cells.append(f'{statistics.median(values):24.3f}' if values else f'{"n/a":>24s}')
        print(f'{side:10s}' + ''.join(cells))
    return 0


if __name__ == '__main__':
    sys.exit(main())
