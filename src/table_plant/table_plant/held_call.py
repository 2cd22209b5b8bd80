"""The guard of the plant's clock against a call of the user's code that does not return (no rclpy).

A controller of the user's composed with the plant answers inside the state's publish, in the plant's thread, as
the built-in does (``nsbc_controller.node``): a thread of its own costs a wake-up a step, which measured 1.19x the
built-in's loop CPU against 1.06x in the plant's thread, guarded (docs/performance.md, "A controller of the user's
at 1 kHz"). What a thread bought - a controller that spins, sleeps or blocks cannot stop the tick or the ramp to
neutral - the guard keeps: :class:`HeldCallGuard` looks, every half of its limit, at the calls the process makes
into the user's code (``shake_table_graph.intra.InlineCall``), and one that has not returned within the limit is
marked held and handed to ``on_held`` on the guard's own thread, which the plant makes its clock's thread for the
rest of the run (``table_plant.node.TablePlantNode.drive``): its ticks go on, the held controller's answers are
missing, the watchdog trips and the table ramps to neutral, as for any silent peer.

The guard wakes a few hundred times a second, never per step; the calls it watches cost two attribute stores.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:                            # (a duck type here: anything with since, held and name)
    from shake_table_graph.intra import InlineCall

#: The longest interval between two looks of the guard [s] (a limit of minutes is still looked at twice a second).
LONGEST_LOOK_S = 0.5


class HeldCallGuard:
    """Watches ``calls`` on a thread of its own; the first one held longer than ``limit_s`` is marked held and
    given to ``on_held(call, held_s)``, called on that thread (it may run the plant's clock from there: the guard
    looks no further).

    Parameters
    ----------
    calls : sequence of InlineCall
        The calls to watch (the list may grow: it is read at each look).
    limit_s : float
        How long a call may last before it is held [s].
    on_held : callable
        What to do with a held call, on the guard's thread.
    name : str
        The guard thread's name.
    clock : callable
        The clock of ``InlineCall.since`` [s] (``time.perf_counter``).

    Notes
    -----
    A call is seen held between ``limit_s`` and ``1.5 limit_s`` after it began (the guard looks every
    ``limit_s / 2``, at most :data:`LONGEST_LOOK_S`).
    """

    def __init__(self, calls: Sequence[InlineCall], limit_s: float, on_held: Callable[[InlineCall, float], None],
                 name: str = 'held-call guard', clock: Callable[[], float] = time.perf_counter) -> None:
        if not limit_s > 0.0:
            raise ValueError(f'held-call guard: limit_s must be > 0, not {limit_s!r}')
        self.calls = calls
        self.limit_s = float(limit_s)
        self.look_s = min(self.limit_s / 2.0, LONGEST_LOOK_S)
        self._on_held = on_held
        self._clock = clock
        self._stop = threading.Lock()
        self._stop.acquire()                 # released by close(): the guard's wait is a timed acquire of it
        #: the call found held, once one was
        self.held: InlineCall | None = None
        self._thread = threading.Thread(target=self._watch, daemon=True, name=name)
        self._thread.start()

    def _watch(self) -> None:
        clock, limit, stop = self._clock, self.limit_s, self._stop
        while not stop.acquire(timeout=self.look_s):
            now = clock()
            for call in self.calls:
                since = call.since
                if since and now - since > limit and not call.held:
                    call.held = True
                    self.held = call
                    self._on_held(call, now - since)
                    return

    def close(self, timeout: float = 1.0) -> None:
        """Stop looking (bounded: a guard running the clock for a held call is the caller's to wait for)."""
        try:
            self._stop.release()
        except RuntimeError:
            pass                             # closed already
        if self.held is None and self._thread is not threading.current_thread():
            self._thread.join(timeout)

    @property
    def thread(self) -> threading.Thread:
        """The guard's thread (the plant's clock runs on it once a call was held)."""
        return self._thread
