#!/usr/bin/env python3
"""An external table controller node, in plain rclpy: what ``shake-table run --controller external`` waits for.

    ./scripts/shake-table run --controller external --out runs/ext &
    python examples/controllers/external_node.py --run runs/ext

It imports nothing of the project but its messages (``shake_table_msgs``) and the control law of
``displacement_tracking.py`` beside it, and follows the protocol of docs/controllers.md ("An external controller
node"): it reads the run's context from the run directory (``controller_context.json``, ``reference.csv``),
subscribes ``/table/state`` and answers each state of its run (``TableState.run`` = the context's ``run_tag``)
with the ``ControllerCommand`` of the next step on ``/controller/command`` (reliable, volatile, depth 1000),
answers the warm-up's states before them (``TableState.run`` = ``warmup_tag``: the neutral table, echoed without
stepping the law), and ends when the run's ``/experiment/status`` says it finished or was aborted. Every wait is
bounded.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from shake_table_msgs.msg import ControllerCommand, ExperimentStatus, TableState

sys.path.insert(0, str(Path(__file__).resolve().parent))
from displacement_tracking import DisplacementTracking  # noqa: E402 - the law beside this file

STEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
STATUS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
FINISHED, ABORTED = 2, 3          # ExperimentStatus.state


def read_context(run_dir: Path, timeout: float) -> tuple[dict, list[list[float]]]:
    """The run's context and its reference rows (acceleration, velocity, displacement), waiting for them."""
    path = run_dir / 'controller_context.json'
    deadline = time.monotonic() + timeout
    while not path.is_file():
        if time.monotonic() > deadline:
            raise SystemExit(f'external_node: no {path} within {timeout:g} s: is "shake-table run --controller '
                             f'external --out {run_dir}" running?')
        time.sleep(0.1)
    context = json.loads(path.read_text())
    with open(run_dir / context['reference']) as f:
        rows = [[float(v) for v in row[1:]] for row in list(csv.reader(f))[1:]]
    return context, rows


def run_beside_the_plant(context: dict) -> str:
    """Run this process (every thread it starts from here: call it before ``rclpy.init()``) on the CPU of the
    plant's clock, where the run names one and this is the plant's machine (the same ``boot_id``); what was done.

    On a VM the hypervisor pauses one vCPU at a time for a few ms: on another vCPU than the plant's, such a pause
    leaves the plant ticking with no answer from this node, and 10 in a row trip the watchdog; on the plant's, it
    pauses both (docs/controllers.md, "Timing")."""
    cpu = context.get('cpu')
    if not cpu:
        return 'the run names no CPU'
    try:
        here = Path('/proc/sys/kernel/random/boot_id').read_text().strip()
    except OSError:
        here = ''
    if here != cpu['boot_id']:
        return 'another machine than the plant\'s: any CPU'
    try:
        os.sched_setaffinity(0, {cpu['index']})
    except (OSError, AttributeError) as err:
        return f'cannot run on CPU {cpu["index"]} ({err}): any CPU'
    return f'on CPU {cpu["index"]}, the plant\'s clock'


class ExternalController(Node):
    """Answers the table states of one run with the displacement-tracking law."""

    def __init__(self, context: dict, rows: list[list[float]], gain: float,
                 name: str = 'external_controller') -> None:
        super().__init__(name)
        self.tag = context['run_tag']
        self.warmup_tag = context['warmup_tag']
        self.acceleration = [r[0] for r in rows]
        advance = int(round(context['model']['delay_s'] / context['dt']))
        self.law = DisplacementTracking([r[2] for r in rows], advance, gain)
        self.topics = context['topics']
        self.pub = self.create_publisher(ControllerCommand, self.topics['command'], STEP_QOS)
        self.create_subscription(ExperimentStatus, self.topics['status'], self.on_status, STATUS_QOS)
        self.ended = None
        self.answered = 0

    def subscribe_states(self) -> None:
        """Take the table states (once the answers have their readers: the plant then sees this node ready)."""
        self.create_subscription(TableState, self.topics['state'], self.on_state, STEP_QOS)

    def on_state(self, msg: TableState) -> None:
        if msg.run == self.warmup_tag:               # the warm-up: answer at once, the law not stepped
            out = ControllerCommand(run=self.warmup_tag, step=msg.step, command=msg.command)
            out.header.stamp = self.get_clock().now().to_msg()
            self.pub.publish(out)
            return
        if msg.run != self.tag or msg.interlocked:   # another run's, or the ramp to neutral: not ours to answer
            return
        k = msg.step
        ff, fb = self.law.update(k, msg.displacement)
        out = ControllerCommand()
        out.run = self.tag
        out.header.stamp = self.get_clock().now().to_msg()
        out.step = k
        out.command = ff + fb
        out.feedforward = ff
        out.feedback = fb
        out.next_feedforward = self.law.feedforward(k + 2)     # the plant's stand-in if the next answer is late
        self.pub.publish(out)
        self.answered += 1

    def on_status(self, msg: ExperimentStatus) -> None:
        if msg.run == self.tag and msg.state in (FINISHED, ABORTED):
            self.ended = msg.reason or ('finished' if msg.state == FINISHED else 'aborted')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--run', required=True, type=Path, help='the run directory (shake-table run --out DIR)')
    parser.add_argument('--gain', type=float, default=0.2, help='K_p of the displacement error (default 0.2)')
    parser.add_argument('--wait', type=float, default=120.0, help='longest wait for the run to appear [s]')
    parser.add_argument('--timeout', type=float, default=3600.0, help='longest the node runs [s]')
    parser.add_argument('--name', default='external_controller', help='the node name (default external_controller)')
    parser.add_argument('--readers', type=int, default=2,
                        help='readers of the answers to wait for before taking states (table_plant, recorder: 2)')
    parser.add_argument('--nice', type=int, default=-12,
                        help='the priority to answer at: -12, as the project runs its own controller beside the '
                             'plant (needs root or CAP_SYS_NICE; else normal priority, with a warning)')
    parser.add_argument('--cpu', choices=('plant', 'any'), default='plant',
                        help="plant: run on the plant's clock CPU where the run names one and this is its machine "
                             '(the default); any: where the scheduler puts it')
    args = parser.parse_args(argv)
    # A 1 kHz answer on a PC that is doing other work: at normal priority a compile or a browser takes the CPU from
    # this node often enough for its answers to be late (docs/controllers.md, "Timing").
    try:
        os.setpriority(os.PRIO_PROCESS, 0, args.nice)
    except OSError as err:
        print(f'external_node: cannot run at nice {args.nice} ({err}): at normal priority, beside busy processes '
              'its answers may be late', file=sys.stderr)
    context, rows = read_context(args.run, args.wait)
    if args.cpu == 'plant':
        print(f'external_node: {run_beside_the_plant(context)}', file=sys.stderr)
    rclpy.init()
    node = ExternalController(context, rows, args.gain, args.name)
    # rclpy's EventsExecutor: the default executor's spin_once cannot keep up with 1000 states a second in Python.
    # Every spin has a timeout (a spin without one does not return to see a signal).
    executor = EventsExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + args.timeout
    try:
        # The handshake: an answer published before a reader has matched is lost for that reader (volatile
        # topics), so the states are taken only once the plant and the recorder read the answers.
        matched_by = time.monotonic() + args.wait
        while node.pub.get_subscription_count() < args.readers and node.ended is None:
            if time.monotonic() > matched_by:
                print(f'external_node: {node.pub.get_subscription_count()} of {args.readers} readers of the '
                      f'answers after {args.wait:g} s', file=sys.stderr)
                return 1
            executor.spin_once(timeout_sec=0.05)
        node.subscribe_states()
        while node.ended is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        linger = time.monotonic() + 1.0             # the last answers acknowledged before the node goes
        while time.monotonic() < linger:
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        print(f'external_node: answered {node.answered} states; the run: {node.ended or "did not end"}',
              file=sys.stderr)
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0 if node.ended is not None else 1


if __name__ == '__main__':
    sys.exit(main())
