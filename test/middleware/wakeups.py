"""Helper of test_middleware.py, one process each:

- ``wakeups.py sub N TOPIC`` takes std_msgs/String on TOPIC until N have come (30 s at most) and prints how many
  came;
- ``wakeups.py pub N TOPIC`` publishes N reliable messages at ~1 kHz to it and prints how many times Fast DDS's
  event thread of this process was woken per message (its voluntary context switches, from /proc).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from std_msgs.msg import String

from shake_table_graph.qos import step_qos
from shake_table_graph.runtime import Runtime


def event_thread_switches() -> int:
    """The voluntary context switches of this process's Fast DDS event threads (``dds.ev.*``)."""
    total = 0
    for task in Path('/proc/self/task').iterdir():
        if (task / 'comm').read_text().startswith('dds.ev'):
            for line in (task / 'status').read_text().splitlines():
                if line.startswith('voluntary_ctxt_switches'):
                    total += int(line.split()[1])
    return total


def main(role: str, amount: str, topic: str) -> int:
    with Runtime(handle_signals=False) as rt:
        node = rclpy.create_node(f'wakeups_{role}{topic.replace("/", "_")}', context=rt.context)   # one name each
        if role == 'sub':
            received = []
            node.create_subscription(String, topic, received.append, step_qos())
            rt.executor.add_node(node)
            end = time.monotonic() + 30.0
            while len(received) < int(amount) and time.monotonic() < end:
                rt.spin_once(0.05)
            print(len(received))
        else:
            pub = node.create_publisher(String, topic, step_qos())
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
            woken = event_thread_switches() - before
            # the reader may still ask for a sample again (a NACK within the suppression is answered after it):
            # the writer stays until every sample is acknowledged, or a sample lost at the end is never sent again
            if not pub.wait_for_all_acked(Duration(seconds=20)):
                print('the reader did not acknowledge every sample within 20 s', file=sys.stderr)
                return 1
            print(f'{woken / n:.3f}')
        node.destroy_node()
    return 0


if __name__ == '__main__':
    sys.exit(main(*sys.argv[1:4]))
