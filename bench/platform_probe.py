"""Benchmark (not a test): can this machine hold a 1 kHz loop of one process per node?

    scripts/bench bench/platform_probe.py [--duration S] [--json FILE]

Four measurements of the machine itself, without the NDE graph, that bound what the graph can reach:

0. **Speed.** A fixed pure-Python loop (ns per iteration, wall and CPU): the same kind of machine has given
   figures several times apart on different days (docs/performance.md), and every other figure of the graph
   scales with it, so quote it beside them.
1. **Pauses.** One busy loop per CPU, pinned, records every gap of more than 1 ms between two reads of the
   clock, and whether the loop's own CPU time advanced in it (if not, the process was not running: the kernel or
   the hypervisor had taken the CPU). Gaps that start within 1 ms of a gap on another CPU are counted as
   *coinciding*: a pause of the whole machine rather than of one CPU.
2. **Timed waits.** ``time.sleep(0.9 ms)``: how late it returns and how much CPU one wait costs. The plant waits
   for its next deadline this way once a period.
3. **One hop.** A 1 kHz publisher and a subscriber in two processes (rclpy ``EventsExecutor``, the project's
   per-step QoS, ``StructureDisturbance``): the one-way latency from the publisher's stamp to the subscriber's
   callback, and the CPU each side spends per message. A step of the graph needs two such hops (state out,
   answer back) inside one period.

On the development machine (docs/performance.md, session 3) a busy loop alone lost the CPU about 10 times a
second for more than 1 ms (up to 45-73 ms), on both CPUs at the same instants; that is why one process per
node cannot answer every step within its tick there while the same nodes grouped in one process can.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import subprocess
import sys
import time

import numpy as np

GAP_S = 0.001


def speed(iterations: int = 2_000_000, repeat: int = 5) -> dict:
    """Median wall and CPU time per iteration of a fixed pure-Python loop (the kind of work a node does)."""
    walls, cpus = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        total = 0
        for i in range(iterations):
            total += i
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return {'loop_ns_per_iteration': float(np.median(walls)) / iterations * 1e9,
            'loop_cpu_ns_per_iteration': float(np.median(cpus)) / iterations * 1e9}


def _busy(cpu: int, duration: float, queue) -> None:
    """Spin on one CPU for ``duration`` s; report the gaps between clock reads longer than GAP_S."""
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError:
        pass
    clock, cpu_clock = time.perf_counter, time.thread_time
    t0 = last = clock()
    last_cpu = cpu_clock()
    gaps = []
    while last - t0 < duration:
        now, now_cpu = clock(), cpu_clock()
        if now - last > GAP_S:
            gaps.append((last - t0, now - last, now_cpu - last_cpu))
        last, last_cpu = now, now_cpu
    queue.put((cpu, gaps))


def pauses(duration: float) -> dict:
    """Gaps of busy loops pinned one per CPU, run at the same time."""
    cpus = sorted(os.sched_getaffinity(0))
    ctx = mp.get_context('spawn')
    queue = ctx.Queue()
    procs = [ctx.Process(target=_busy, args=(c, duration, queue)) for c in cpus]
    for p in procs:
        p.start()
    results = dict(queue.get() for _ in procs)
    for p in procs:
        p.join()
    out: dict = {'duration_s': duration, 'cpus': {}}
    starts = {c: np.array([g[0] for g in results[c]]) for c in cpus}
    for c in cpus:
        gaps = results[c]
        lengths = np.array([g[1] for g in gaps]) * 1e3
        descheduled = sum(1 for g in gaps if g[2] < 0.5 * g[1])
        others = [starts[o] for o in cpus if o != c]
        coinciding = sum(1 for s in starts[c] if any(np.any(np.abs(o - s) < 1e-3) for o in others))
        out['cpus'][c] = {
            'gaps': len(gaps), 'per_s': len(gaps) / duration,
            'p50_ms': float(np.median(lengths)) if gaps else None,
            'max_ms': float(lengths.max()) if gaps else None,
            'lost_share': float(lengths.sum() / 1e3 / duration),
            'not_running': descheduled, 'coinciding_with_another_cpu': coinciding,
            'over_5ms': int(np.count_nonzero(lengths > 5.0)),
        }
    return out


def timed_waits(n: int = 2000, wait: float = 0.0009) -> dict:
    """Lateness and CPU cost of ``time.sleep(wait)``."""
    late = np.empty(n)
    t_cpu = time.process_time()
    for i in range(n):
        t = time.perf_counter()
        time.sleep(wait)
        late[i] = time.perf_counter() - t - wait
    cpu = (time.process_time() - t_cpu) / n
    return {'wait_ms': wait * 1e3, 'late_p50_us': float(np.median(late) * 1e6),
            'late_p99_us': float(np.percentile(late, 99) * 1e6), 'cpu_per_wait_us': cpu * 1e6}


_HOP_CHILD = r'''
import sys, time, rclpy
from rclpy.experimental import EventsExecutor
from rclpy.task import Future
from shake_table_graph.qos import step_qos
from shake_table_msgs.msg import StructureDisturbance
role, duration = sys.argv[1], float(sys.argv[2])
rclpy.init()
node = rclpy.create_node('probe_' + role)
ex = EventsExecutor()
ex.add_node(node)
if role == 'pub':
    pub = node.create_publisher(StructureDisturbance, '/probe/hop', step_qos())
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    time.sleep(2.0)    # let the subscriber discover the publisher too
    msg = StructureDisturbance()
    n, c0 = 0, time.process_time()
    t0 = nxt = time.perf_counter()
    while time.perf_counter() - t0 < duration:
        now = time.perf_counter()
        if now >= nxt:
            nxt += 0.001
            msg.step = n
            t = time.time_ns()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
            pub.publish(msg)
            n += 1
        else:
            time.sleep(max(0.0, nxt - now - 1e-4))
    print('pub', n, (time.process_time() - c0) / max(n, 1), flush=True)
    time.sleep(1.0)
else:
    lat, last, first = [], [time.monotonic() + 30.0], []
    def on_msg(m):
        lat.append(time.time_ns() - (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec))
        last[0] = time.monotonic()
        if not first:
            first.append(m.step)
    node.create_subscription(StructureDisturbance, '/probe/hop', on_msg, step_qos())
    done = Future()
    def quiet():    # the publisher has finished (or never came): 1 s without a message
        if time.monotonic() - last[0] > 1.0 and not done.done():
            done.set_result(True)
    node.create_timer(0.2, quiet)
    c0 = time.process_time()
    ex.spin_until_future_complete(done, timeout_sec=duration + 60.0)
    print('sub', (first or [0])[0], (time.process_time() - c0) / max(len(lat), 1), ' '.join(str(v) for v in lat),
          flush=True)
'''


def one_hop(duration: float) -> dict:
    """One-way latency and per-message CPU of a 1 kHz topic between two processes."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(90 + os.getpid() % 10)    # away from a graph running on the default domain
    cmd = [sys.executable, '-c', _HOP_CHILD]
    sub = subprocess.Popen(cmd + ['sub', str(duration)], stdout=subprocess.PIPE, text=True, env=env)
    time.sleep(1.5)
    pub = subprocess.run(cmd + ['pub', str(duration)], capture_output=True, text=True, env=env, timeout=120)
    sub_out, _ = sub.communicate(timeout=120)
    try:
        _, n, pub_cpu = pub.stdout.split()
        fields = sub_out.split()
        first, sub_cpu, lat = int(fields[1]), float(fields[2]), np.array([int(v) for v in fields[3:]]) / 1e3
    except (ValueError, IndexError) as err:
        raise RuntimeError(f'the hop probe failed (run it as scripts/bench bench/platform_probe.py, so that the '
                           f'project is importable): publisher said {pub.stdout!r} {pub.stderr[-500:]!r}, '
                           f'subscriber said {sub_out[:200]!r}') from err
    # The publisher sees the match before the subscriber does; a reader drops what comes from a writer it has not
    # discovered yet, so the hop is counted from the first message received.
    return {'sent': int(n) - first, 'received': int(lat.size), 'first_step_received': first,
            'latency_p50_us': float(np.percentile(lat, 50)),
            'latency_p90_us': float(np.percentile(lat, 90)), 'latency_p99_us': float(np.percentile(lat, 99)),
            'over_500us': int(np.count_nonzero(lat > 500.0)), 'pub_cpu_per_msg_us': float(pub_cpu) * 1e6,
            'sub_cpu_per_msg_us': sub_cpu * 1e6}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=10.0, help='seconds of each measurement')
    parser.add_argument('--json', help='also write the results here')
    args = parser.parse_args()
    print(f'machine: {platform.machine()}, {os.cpu_count()} CPUs, {platform.release()}, '
          f'Python {platform.python_version()}')
    print('0. speed: a fixed pure-Python loop ...', flush=True)
    result = {'speed': speed()}
    print(f"   {result['speed']['loop_ns_per_iteration']:.0f} ns per iteration "
          f"({result['speed']['loop_cpu_ns_per_iteration']:.0f} ns of CPU)")
    print(f'1. pauses: one busy loop per CPU for {args.duration:g} s ...', flush=True)
    result['pauses'] = pauses(args.duration)
    print('   cpu  gaps>1ms  per s  p50 ms  max ms  >5ms  lost  not running  at the same time on another CPU')
    for c, r in result['pauses']['cpus'].items():
        if r['gaps']:
            print(f"   {c:3d}  {r['gaps']:8d}  {r['per_s']:5.1f}  {r['p50_ms']:6.2f}  {r['max_ms']:6.1f}  "
                  f"{r['over_5ms']:4d}  {100 * r['lost_share']:4.1f}%  {r['not_running']:11d}  "
                  f"{r['coinciding_with_another_cpu']}")
        else:
            print(f'   {c:3d}         0')
    print('2. timed waits ...', flush=True)
    result['timed_waits'] = tw = timed_waits()
    print(f"   sleep({tw['wait_ms']:.1f} ms) returns {tw['late_p50_us']:.0f} us late (p50), "
          f"{tw['late_p99_us']:.0f} us (p99); {tw['cpu_per_wait_us']:.0f} us CPU per wait")
    print(f'3. one hop at 1 kHz between two processes for {args.duration:g} s ...', flush=True)
    result['one_hop'] = h = one_hop(args.duration)
    print(f"   {h['received']}/{h['sent']} received after the first (step {h['first_step_received']}); "
          f"one-way latency p50 {h['latency_p50_us']:.0f} us, "
          f"p90 {h['latency_p90_us']:.0f} us, p99 {h['latency_p99_us']:.0f} us, {h['over_500us']} over 500 us; "
          f"CPU per message: publisher {h['pub_cpu_per_msg_us']:.0f} us, subscriber {h['sub_cpu_per_msg_us']:.0f} us")
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(result, f, indent=2)
    print(json.dumps(result))


if __name__ == '__main__':
    main()
