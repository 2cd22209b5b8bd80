"""The guard of the plant's clock against a call of the user's code that does not return (table_plant.held_call).

The guard's clock is the test's: what it decides is checked at made-up times, the looks it takes are real and
waited for with a bound.
"""

from __future__ import annotations

import threading

import pytest

from shake_table_graph import intra
from shake_table_graph.intra import InlineCall
from table_plant.held_call import LONGEST_LOOK_S, HeldCallGuard

pytestmark = pytest.mark.unit
WAIT_S = 10.0          # the bound on every wait for the guard's thread


class Clock:
    """A clock the test sets; each reading is counted, so the test can wait for the guard's next looks."""

    def __init__(self, now: float = 100.0) -> None:
        self.now = now
        self.readings = 0
        self._read = threading.Condition()

    def __call__(self) -> float:
        with self._read:
            self.readings += 1
            self._read.notify_all()
        return self.now

    def wait_for_looks(self, looks: int) -> None:
        with self._read:
            target = self.readings + looks
            assert self._read.wait_for(lambda: self.readings >= target, WAIT_S), 'the guard stopped looking'


def _guard(calls, limit=0.02, clock=None):
    held = []
    done = threading.Event()

    def on_held(call, held_s):
        held.append((call, held_s, threading.current_thread()))
        done.set()
    guard = HeldCallGuard(calls, limit, on_held, clock=clock or Clock())
    return guard, held, done


def test_a_call_that_returns_within_the_limit_is_never_held():
    clock = Clock()
    call = InlineCall('controller mine.py')
    guard, held, _ = _guard([call], limit=0.02, clock=clock)
    try:
        for _ in range(5):
            call.since = clock.now
            clock.now += 0.019                   # in the call, just within the limit
            clock.wait_for_looks(2)
            call.since = 0.0                     # returned
            clock.now += 10.0                    # between calls: however long, nothing is held
            clock.wait_for_looks(2)
        assert not held and not call.held and guard.held is None
    finally:
        guard.close()


def test_a_call_held_past_the_limit_is_marked_and_handed_over_on_the_guards_thread_once():
    clock = Clock()
    calls = [InlineCall('controller fast.py'), InlineCall('controller stuck.py')]
    guard, held, done = _guard(calls, limit=0.02, clock=clock)
    calls[1].since = clock.now
    clock.now += 0.0201
    assert done.wait(WAIT_S), 'a held call was not found'
    call, held_s, thread = held[0]
    assert call is calls[1] and call.held and guard.held is call and not calls[0].held
    assert held_s == pytest.approx(0.0201)
    assert thread is guard.thread and thread is not threading.current_thread()
    calls[0].since = clock.now - 1.0             # another held call: the guard looks no further
    guard.thread.join(WAIT_S)
    assert not guard.thread.is_alive() and len(held) == 1 and not calls[0].held
    guard.close()


def test_the_guard_reads_the_calls_as_they_are_added():
    clock = Clock()
    calls: list[InlineCall] = []
    guard, held, done = _guard(calls, clock=clock)
    clock.wait_for_looks(1)
    late = InlineCall('controller late.py')
    late.since = clock.now - 1.0
    calls.append(late)
    assert done.wait(WAIT_S) and held[0][0] is late
    guard.close()


def test_close_ends_the_guard_without_a_look_more():
    clock = Clock()
    call = InlineCall('controller mine.py')
    guard, held, _ = _guard([call], limit=60.0, clock=clock)
    guard.close()
    assert not guard.thread.is_alive()
    call.since = clock.now - 3600.0
    assert not held
    guard.close()                                # twice: nothing more


@pytest.mark.parametrize('limit,look', [(0.01, 0.005), (2.0, LONGEST_LOOK_S)], ids=['watchdog-10ms', 'minutes'])
def test_the_guard_looks_every_half_limit_at_most_half_a_second(limit, look):
    guard, _, _ = _guard([], limit=limit)
    assert guard.look_s == pytest.approx(look)
    guard.close()


@pytest.mark.parametrize('limit', [0.0, -1.0, float('nan')], ids=['zero', 'negative', 'nan'])
def test_a_limit_not_above_zero_is_refused(limit):
    with pytest.raises(ValueError, match='limit_s must be > 0'):
        HeldCallGuard([], limit, lambda call, held_s: None)


def test_in_the_plants_process_the_users_code_takes_the_state_after_the_projects_nodes():
    """A call of the user's code that holds the plant's publish must not keep the state from the others there (the
    structure answers it: only the held controller's answer is missing)."""
    order = []
    topic = '/test/held_call/order'
    try:
        intra._LocalSubscription(topic, lambda raw: order.append('structure'))
        intra._LocalSubscription(topic, lambda raw: order.append('users controller'), last=True)
        intra._LocalSubscription(topic, lambda raw: order.append('another of the project'))
        for callback in intra._callbacks[topic]:
            callback(b'')
        assert order == ['structure', 'another of the project', 'users controller']
    finally:
        intra._callbacks.pop(topic, None)
        intra._last.pop(topic, None)
