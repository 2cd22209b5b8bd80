"""Helper of test_middleware.py, one process each:

- ``wakeups.py sub N`` takes std_msgs/String on /wakeups until N have come (30 s at most) and prints how many came;
- ``wakeups.py pub N`` publishes N reliable messages at ~1 kHz to it and prints how many times Fast DDS's event
  thread of this process was woken per message (its voluntary context switches, from /proc).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import rclpy
from std_msgs.msg import String

from shake_table_graph.qos import step_qos
from shake_table_graph.runtime import Runtime

TOPIC = '/wakeups'


def event_thread_switches() -> int:
    """The voluntary context switches of this process's Fast DDS event threads (``dds.ev.*``)."""
    total = 0
    for task in Path('/proc/self/task').iterdir():
        if (task / 'comm').read_text().startswith('dds.ev'):
            for line in (task / 'status').read_text().splitlines():
                if line.startswith('voluntary_ctxt_switches'):
                    total += int(line.split()[1])
    return total


def main(role: str, amount: str) -> int:
    with Runtime(handle_signals=False) as rt:
        node = rclpy.create_node(f'wakeups_{role}', context=rt.context)
        if role == 'sub':
            received = []
            node.create_subscription(String, TOPIC, received.append, step_qos())
            rt.executor.add_node(node)
            end = time.monotonic() + 30.0
            while len(received) < int(amount) and time.monotonic() < end:
                rt.spin_once(0.05)
            print(len(received))
        else:
            pub = node.create_publisher(String, TOPIC, step_qos())
            deadline = time.monotonic() + 20.0
            while pub.get_subscription_count() < 1:
                if time.monotonic() > deadline:
                    print('no subscriber within 20 s', file=sys.stderr)
                    return 1
                time.sleep(0.05)
            time.sleep(0.5)                      # discovery's own events settle
            msg = String(data='x' * 100)
            n = int(amount)
            before = event_thread_switches()
            for _ in range(n):
                pub.publish(msg)
                time.sleep(0.001)
            print(f'{(event_thread_switches() - before) / n:.3f}')
        node.destroy_node()
    return 0


if __name__ == '__main__':
    sys.exit(main(*sys.argv[1:3]))
