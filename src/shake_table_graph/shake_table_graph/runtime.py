"""The one runtime of the graph: every node's ``main()``, ``compose``, the launcher and the test fixtures.

:class:`Runtime` is an rclpy context of its own, initialised without rclpy's signal handlers, with its executor
and a stop flag; :func:`run_nodes` spins nodes in it until they are done.

A node that ends by itself (the experiment finished) sets ``node.done = True`` and ``node.exit_code``; the loop
then returns. SIGINT and SIGTERM set a flag that the loop polls, so a signal never interrupts a callback
half-way, and every node is destroyed (recorder: bag finalised) before the process exits.

In a process that holds the table plant, a signal during the run is an interlock: the plant ramps the table to
neutral and ends the run, and the other nodes of the process finish with it (within ``GRACE_S``); a second
signal never cuts the ramp (the plant says that it completes it), and stops at once once the table is at rest.
Elsewhere a signal stops the process at once.

Teardown: the nodes are removed from the executor, which is given a moment to unregister their callbacks from
the middleware, before they are destroyed (EventsExecutor keeps a subscription in use until it has); then the
executor and the context are shut down. The whole teardown is bounded by ``TEARDOWN_S``: past it, faulthandler
writes the Python stack of every thread to the log and the process exits with status 1 - a process whose work
is done (the bag finalised) never hangs in its shutdown, and the log says where it would have.
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from shake_table_graph.middleware import use_graph_profile


#: After a signal, how long the other nodes of a plant's process may take to finish the run [s].
GRACE_S = 30.0
#: The longest teardown of a process after its nodes are done [s] (then: stacks to the log, exit status 1).
TEARDOWN_S = 5.0


class StopFlag:
    """Set by SIGINT/SIGTERM; the spin loop polls it. ``count`` is the number of signals received."""

    def __init__(self) -> None:
        self.signal_name = ''
        self.count = 0
        self.time = 0.0

    def __bool__(self) -> bool:
        return bool(self.signal_name)

    def __call__(self, signum: int, _frame) -> None:
        self.signal_name = signal.Signals(signum).name
        self.count += 1
        if self.count == 1:
            self.time = time.monotonic()

    def install(self) -> None:
        """Handle SIGINT and SIGTERM with this flag."""
        signal.signal(signal.SIGINT, self)
        signal.signal(signal.SIGTERM, self)


def finish_when_acked(node: Node, publishers, timeout: float = 5.0) -> None:
    """Mark ``node`` done once every subscriber has acknowledged what ``publishers`` sent (reliable QoS).

    A process that exits right after the end would otherwise take its unacknowledged samples with it, and a
    subscriber that lags (the recorder) would lose the tail of the run. The wait is a 10 ms poll on a timer, not
    a blocking call: in a composed process a blocked callback would stop the table's clock (the ramp to neutral
    after an abort ran 2.5 s late that way).
    """
    if getattr(node, '_ack_timer', None) is not None:
        return
    deadline = time.monotonic() + timeout
    now = Duration(nanoseconds=0)

    def poll() -> None:
        pending = [pub for pub in publishers if not pub.wait_for_all_acked(now)]
        if pending and time.monotonic() < deadline:
            return
        for pub in pending:
            node.get_logger().warning(f'{pub.topic_name}: not all samples acknowledged within {timeout:g} s')
        node._ack_timer.cancel()
        node.done = True
    node._ack_timer = node.create_timer(0.01, poll)


def make_executor(context=None):
    """The executor of every node: ``EventsExecutor`` holds 1 kHz here where SingleThreadedExecutor does not
    (docs/architecture.md "Executor"); it is driven by a ``spin_once`` loop, which was verified to shut down
    cleanly.
    ``SHAKE_TABLE_EXECUTOR=single`` selects SingleThreadedExecutor, the baseline of bench/loop_timing.py."""
    cls = SingleThreadedExecutor if os.environ.get('SHAKE_TABLE_EXECUTOR') == 'single' else EventsExecutor
    return cls(context=context) if context is not None else cls()


def spin_for(executor, timeout_sec: float) -> None:
    """Handle every event of ``executor`` for ``timeout_sec`` seconds.

    ``EventsExecutor`` stays in C++ for the whole span when it spins until a future (one that never completes)
    with a timeout - Jazzy's ``EventsExecutor.spin()`` takes no timeout. A ``spin_once`` returns to Python after
    each event, which cost ~40-100 us of CPU per call here: per message of a 1 kHz topic.
    SingleThreadedExecutor has no such loop; it takes one event per ``spin_once``.
    """
    if isinstance(executor, SingleThreadedExecutor):
        executor.spin_once(timeout_sec=timeout_sec)
    else:
        executor.spin_until_future_complete(Future(), timeout_sec=timeout_sec)


def spin_nodes(nodes: Sequence[Node], executor, stop: StopFlag, context=None) -> None:
    """Spin until every node is done, the flag is set or the context shuts down.

    A node with a ``drive(executor, stop, context)`` method (the plant's wall clock) runs its own loop, which
    spins the executor - and with it every other node of the process - between its deadlines.
    """
    for node in nodes:
        executor.add_node(node)
    try:
        for node in nodes:
            if hasattr(node, 'drive'):
                node.drive(executor, stop, context)
        while rclpy.ok(context=context) and not all(getattr(n, 'done', False) for n in nodes):
            # A plant that is ending a run (``finishing``) lets the others of its process finish with it.
            graceful = any(getattr(n, 'finishing', False) for n in nodes)
            if stop and (not graceful or stop.count > 1 or time.monotonic() - stop.time > GRACE_S):
                break
            spin_for(executor, 0.05)
    except ExternalShutdownException:
        pass


def close_nodes(nodes: Sequence[Node], executor, stop: StopFlag) -> None:
    """Log, remove and destroy the nodes (their ``destroy_node`` finalises what they own; module docstring:
    Teardown)."""
    for node in nodes:
        node.get_logger().info(f'shutting down ({stop.signal_name or "done"})')
        executor.remove_node(node)
    if nodes:
        try:
            executor.spin_once(timeout_sec=0.0)      # the executor unregisters the removed nodes' callbacks
        except Exception:  # noqa: BLE001 - a context already shut down: nothing left to unregister
            pass
    for node in nodes:
        node.destroy_node()


class Runtime:
    """An rclpy context of its own with its executor and stop flag: ``with Runtime(args) as rt: ...``.

    The context is initialised without rclpy's signal handlers (they would invalidate it before the nodes can log
    and clean up); with ``handle_signals`` SIGINT and SIGTERM set :attr:`stop` instead, and the previous handlers
    are back after the ``with``. On leaving, the executor and the context are shut down. Before the context is
    initialised, the graph's Fast DDS profile is chosen for the process unless the user has one
    (:func:`shake_table_graph.middleware.use_graph_profile`).

    Parameters
    ----------
    args : sequence of str, optional
        Command-line arguments (``--ros-args ...`` is what rclpy reads); none by default.
    handle_signals : bool
        Install :attr:`stop` as the SIGINT and SIGTERM handler for the lifetime of the runtime.
    """

    def __init__(self, args: Sequence[str] | None = None, handle_signals: bool = True) -> None:
        self.args = list(args) if args is not None else []
        self.handle_signals = handle_signals
        self.context = rclpy.context.Context()
        self.stop = StopFlag()
        self.executor = None
        self._old_handlers: tuple | None = None

    def __enter__(self) -> Runtime:
        use_graph_profile()             # read by the middleware when this process's first participant is created
        if self.handle_signals:         # first: a signal while rclpy initialises sets the flag too
            self._old_handlers = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
            self.stop.install()
        try:
            rclpy.init(args=self.args, context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        except BaseException:
            self._restore_handlers()
            raise
        self.executor = make_executor(self.context)
        return self

    def spin(self, nodes: Sequence[Node]) -> None:
        """Spin ``nodes`` until every one is done, a signal came or the context shut down (:func:`spin_nodes`)."""
        spin_nodes(nodes, self.executor, self.stop, self.context)

    def spin_once(self, timeout_sec: float) -> None:
        """Handle every event for ``timeout_sec`` seconds (:func:`spin_for`)."""
        spin_for(self.executor, timeout_sec)

    def close(self, nodes: Sequence[Node]) -> None:
        """Remove and destroy ``nodes`` (:func:`close_nodes`)."""
        close_nodes(nodes, self.executor, self.stop)

    def __exit__(self, *_exc) -> None:
        try:
            self.executor.shutdown(timeout_sec=1.0)
            if self.context.ok():
                rclpy.shutdown(context=self.context)
        finally:
            self._restore_handlers()

    def _restore_handlers(self) -> None:
        if self._old_handlers is not None:
            signal.signal(signal.SIGINT, self._old_handlers[0])
            signal.signal(signal.SIGTERM, self._old_handlers[1])
            self._old_handlers = None


def run_nodes(factories: Sequence[Callable[..., Node]], args: Sequence[str] | None = None) -> int:
    """Create the nodes from ``factories`` (each called with ``context=``), spin them until they are done or
    signalled, and return the process's exit status (the largest of the nodes', 2 for a parameter error)."""
    nodes: list[Node] = []
    code = 0
    runtime = Runtime(args if args is not None else sys.argv)
    with runtime:
        try:
            for factory in factories:
                nodes.append(factory(context=runtime.context))
            runtime.spin(nodes)
            code = max([int(getattr(n, 'exit_code', 0)) for n in nodes] + [0])
        except (ValueError, RuntimeError, ParameterException) as err:
            # Parameter validation and pre-flight errors: one clear line, non-zero exit.
            name = getattr(factories[len(nodes)], '__name__', 'node') if len(nodes) < len(factories) else 'node'
            print(f'{name}: error: {err}', file=sys.stderr)
            code = 2
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            faulthandler.dump_traceback_later(TEARDOWN_S, exit=True)
            runtime.close(nodes)
    faulthandler.cancel_dump_traceback_later()
    return code


def run_node(factory: Callable[..., Node], args: Sequence[str] | None = None) -> int:
    """Create the node from ``factory``, spin it until it is done or signalled, and return its exit status."""
    return run_nodes([factory], args)
