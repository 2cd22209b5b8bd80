"""One ``main()`` for every node of the project: init, spin until SIGINT/SIGTERM, clean shutdown, exit 0."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions


class StopFlag:
    """Set by SIGINT/SIGTERM; the spin loop polls it, so a signal never interrupts a callback half-way."""

    def __init__(self) -> None:
        self.signal_name = ''

    def __bool__(self) -> bool:
        return bool(self.signal_name)

    def __call__(self, signum: int, _frame) -> None:
        self.signal_name = signal.Signals(signum).name


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Create the node from ``factory`` and spin it until it is signalled or shuts itself down.

    SIGTERM is treated like SIGINT, so ``kill`` ends a node as cleanly as Ctrl-C. Returns the exit status (0
    after a normal or interrupted run).
    """
    # rclpy's own handler would invalidate the context before we can log and clean up; we handle both signals.
    rclpy.init(args=list(args) if args is not None else sys.argv,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = StopFlag()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    node = None
    executor = SingleThreadedExecutor()
    try:
        node = factory()
        executor.add_node(node)
        while rclpy.ok() and not stop:
            executor.spin_once(timeout_sec=0.05)
    except ExternalShutdownException:
        pass
    finally:
        if node is not None:
            node.get_logger().info(f'shutting down ({stop.signal_name or "done"})')
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
