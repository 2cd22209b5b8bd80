"""Intra-process delivery of the per-step messages between the nodes of the 1 kHz loop composed in one process.

rclcpp delivers between a publisher and a subscription of one process without the middleware (intra-process
communication); rclpy does not, and there each of the loop process's four deliveries a step (the state to the
controller and to the structure, their answers to the plant) cost an executor wake-up, a take and a callback:
most of that process's CPU. When the plant, the controller and the structure share a process (``--launch grouped``
and ``composed``), :func:`composed` turns this on for the topics one of them publishes and another takes:

- the publisher (:class:`StepPublisher`) publishes through the middleware, for the nodes of other processes (the
  recorder, the scorer, a live view, ``ros2 topic echo``), and then calls the callback of each subscription of
  this process with the same CDR bytes;
- such a subscription (:func:`subscribe_step`) takes no middleware subscription, so nothing arrives twice;
- the counts the nodes wait for before a run (subscribers of a publisher, publishers of a subscription) include
  the intra-process ones, so the start-up handshakes are those of the middleware.

The messages, the bag and every other process see are unchanged; one process per node (``--launch processes``)
uses the middleware alone. The callbacks run in the publisher's call: the plant's tick publishes the state, the
controller and the structure answer inside that call, and their answers are in before the plant's next tick.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Protocol

from rclpy.node import Node
from rclpy.publisher import Publisher

from shake_table_graph.topics import COMMAND_TOPIC, DISTURBANCE_TOPIC, STATE_TOPIC

#: The per-step topics and the loop node that publishes each.
PUBLISHER_OF = {STATE_TOPIC: 'table_plant', COMMAND_TOPIC: 'nsbc_controller', DISTURBANCE_TOPIC: 'numerical_structure'}

_composed: set[str] = set()                       # the loop's nodes composed in this process
_loop_only = False                                # ... and no other node
_callbacks: dict[str, list[Callable[[bytes], None]]] = {}
_publishers: dict[str, int] = {}
_sources: list[AnswerSource] = []
_inline_calls: list[InlineCall] = []
_warnings: list[str] = []
_last: dict[str, set[int]] = {}                    # the callbacks called after the others, by topic


class AnswerSource(Protocol):
    """Answers made outside the plant's thread for a node of this process (a controller of the user's on a thread
    or in a process of its own, ``nsbc_controller.controller_thread``, ``controller_process``): the plant's clock
    loop takes them between its ticks, so that they are in before the tick that needs them, and waits on
    :meth:`fileno` with ``select`` after :meth:`expect`."""

    def fileno(self) -> int:
        """A descriptor that becomes readable when answers arrive; -1 when there is none any more."""

    def expect(self) -> bool:
        """The loop is about to wait on :meth:`fileno` (a source may signal it only then); True when an answer is
        already there to take."""

    def take(self, readable: bool = False) -> None:
        """Publish the answers that have arrived (cheap when none has); ``readable``: ``select`` said so."""


class InlineCall:
    """Where a node of this process runs code of the user's inside the plant's thread (a controller of the contract
    answering in the state's publish, ``nsbc_controller.node``): the node sets :attr:`since` when it calls that
    code and clears it when the call returns, the plant's guard (``table_plant.held_call``) watches it, and a call
    held past the guard's limit is marked :attr:`held`: the plant's clock has gone on on another thread, and the
    node raises :class:`HeldCallReturned` when (if) the call returns."""

    __slots__ = ('name', 'since', 'held')

    def __init__(self, name: str) -> None:
        self.name = name
        #: ``time.perf_counter()`` when the current call began; 0.0 between calls
        self.since = 0.0
        #: set by the guard once the call was held past its limit (never cleared: the run goes on without it)
        self.held = False


class HeldCallReturned(BaseException):
    """Raised in the plant's former thread when a call the guard found held (:class:`InlineCall`) returns: it
    unwinds that thread out of the tick it was in, past the user's code and every ``except Exception``, to the
    plant's :meth:`drive`, which leaves the rest of the run to the thread that took the clock over."""


#: Python's thread switch interval while the user's code in this process may keep the plant's clock from the
#: interpreter (a controller behind on its thread, a call held in the plant's former thread) [s]: a controller
#: spinning in Python hands the interpreter back within this time (the default 5 ms would let it hold the tick
#: for 5 ms at a time).
SWITCH_S = 1e-4


class _Tick:
    """The plant's latest tick, for the nodes answering inside it."""

    __slots__ = ('answer_by',)

    def __init__(self) -> None:
        #: ``time.perf_counter()`` by which the answers to the latest state are due (its tick + one period; infinite
        #: where the clock waits for them: lockstep)
        self.answer_by = float('inf')


#: The plant's latest tick (set by ``table_plant.node`` before it publishes each state).
TICK = _Tick()


@contextmanager
def composed(names: Iterable[str]) -> Iterator[None]:
    """Intra-process delivery among the loop nodes of ``names`` while the block runs (the nodes are created in it).

    Only the topics whose publisher and subscriber are both among them are delivered in the process; a run with
    one of them alone in a process (or none) uses the middleware alone.
    """
    global _composed, _loop_only
    if _composed:
        raise RuntimeError('intra-process delivery is already set up in this process')
    loop = set(names) & set(PUBLISHER_OF.values())
    _composed = loop if len(loop) > 1 else set()
    _loop_only = bool(_composed) and set(names) <= loop
    try:
        yield
    finally:
        _composed = set()
        _loop_only = False
        _callbacks.clear()
        _publishers.clear()
        _sources.clear()
        _inline_calls.clear()
        _warnings.clear()
        _last.clear()
        TICK.answer_by = float('inf')


def _local(topic: str, node_name: str) -> bool:
    return node_name in _composed and PUBLISHER_OF.get(topic) in _composed


class StepPublisher:
    """A per-step publisher: the middleware's, plus a direct call of this process's subscriptions (module
    docstring). Everything else (``wait_for_all_acked``, ``topic_name``, ...) is the rclpy publisher's."""

    def __init__(self, node: Node, msg_type, topic: str, qos) -> None:
        self._publisher: Publisher = node.create_publisher(msg_type, topic, qos)
        self._local = _local(topic, node.get_name())
        if self._local:
            _publishers[topic] = _publishers.get(topic, 0) + 1
        self._callbacks = _callbacks.setdefault(topic, []) if self._local else []

    def publish(self, raw: bytes) -> None:
        """Publish the CDR bytes ``raw`` (:mod:`shake_table_graph.wire`)."""
        self._publisher.publish(raw)
        for callback in self._callbacks:
            callback(raw)

    def get_subscription_count(self) -> int:
        """The middleware's subscriptions and this process's."""
        return self._publisher.get_subscription_count() + len(self._callbacks)

    def __getattr__(self, name: str):
        if name == '_publisher':            # not created (its creation raised): no recursion
            raise AttributeError(name)
        return getattr(self._publisher, name)


class _LocalSubscription:
    """A subscription served by this process's :class:`StepPublisher` (no middleware subscription); ``last``: called
    after every other (the user's code, which may hold the call: the project's own nodes have their message)."""

    def __init__(self, topic: str, callback: Callable[[bytes], None], last: bool = False) -> None:
        self.topic_name = topic
        callbacks = _callbacks.setdefault(topic, [])
        if last:
            _last.setdefault(topic, set()).add(id(callback))
            callbacks.append(callback)
        else:
            at = len(callbacks)
            while at and id(callbacks[at - 1]) in _last.get(topic, ()):
                at -= 1
            callbacks.insert(at, callback)

    def get_publisher_count(self) -> int:
        """The publishers of this process (the middleware's are not subscribed)."""
        return _publishers.get(self.topic_name, 0)


def subscribe_step(node: Node, msg_type, topic: str, callback: Callable[[bytes], None], qos, last: bool = False):
    """A raw (CDR bytes) subscription of ``node`` to the per-step ``topic``: in the process when its publisher is
    composed with ``node`` (``last``: called after the others, :class:`_LocalSubscription`), else the
    middleware's."""
    if _local(topic, node.get_name()):
        return _LocalSubscription(topic, callback, last)
    return node.create_subscription(msg_type, topic, callback, qos, raw=True)


def in_process(subscription) -> bool:
    """Whether ``subscription`` (of :func:`subscribe_step`) is served in the process: its messages arrive inside
    their publisher's call, not through the executor."""
    return isinstance(subscription, _LocalSubscription)


def delivered_in_process(topic: str, node_name: str) -> bool:
    """Whether ``node_name`` takes ``topic`` inside its publisher's call (so, for the state, in the plant's
    thread)."""
    return _local(topic, node_name)


def add_answer_source(source: AnswerSource) -> None:
    """Have the plant's clock loop take ``source``'s answers (:class:`AnswerSource`)."""
    _sources.append(source)


def answer_sources() -> list[AnswerSource]:
    """The answer sources of this process (the list itself: the plant reads it once)."""
    return _sources


def add_inline_call(name: str) -> InlineCall:
    """Register a call of the user's code made in the plant's thread, named ``name`` in the messages; the plant's
    guard watches it (:class:`InlineCall`)."""
    call = InlineCall(name)
    _inline_calls.append(call)
    return call


def inline_calls() -> list[InlineCall]:
    """The calls of the user's code made in the plant's thread of this process (the list itself)."""
    return _inline_calls


def add_warning(text: str) -> None:
    """A warning of a loop node for the run's summary (the plant's end record carries those of its process)."""
    _warnings.append(text)


def loop_warnings() -> list[str]:
    """The warnings the loop nodes of this process gave for the run's summary (:func:`add_warning`)."""
    return list(_warnings)


def loop_only() -> bool:
    """Whether this process holds the loop's nodes, delivering to each other in the process, and no other node:
    then its executor has no per-step work (``--launch grouped``; ``composed`` has the recorder and the scorer)."""
    return _loop_only


def local_subscriptions(topic: str) -> int:
    """How many subscriptions of this process ``topic`` has in the process (for a count of the ROS graph's)."""
    return len(_callbacks.get(topic, ())) if topic in PUBLISHER_OF and PUBLISHER_OF[topic] in _composed else 0
