"""A controller of the contract on a thread of its own in the loop's process, which the plant's tick never waits on.

In the loop's process (``--launch grouped``) the plant publishes each state and the answering nodes answer inside
that call (``shake_table_graph.intra``); a controller of the user's does too, its calls watched by the plant's guard
(``nsbc_controller.node``, ``table_plant.held_call``). One that is slower than the period there - two updates in a
row past it - would hold the plant's tick each step: the node moves it to a :class:`ControllerThread` (the same
controller, adopted) for the rest of the run, where the plant's tick never waits on it; ``controller_isolation:
thread`` runs it so from the start. The contract is unchanged (``ContractController``, as in the node or offline):

- the state of each step is put on a queue (``queue.SimpleQueue``, in C) that the thread waits on, and the answer
  appended to a deque; the loop takes the answers that are there at its deadline (:meth:`ControllerThread.poll`)
  and never waits on the thread: a late answer is late, stood in for, and ended by the watchdog with the ramp, as
  for any peer. Only while the loop waits for an answer past its deadline (``select`` on :meth:`fileno`, after
  :meth:`expect`) does the thread write a byte down a pipe to wake it: two system calls a step saved on time;
- the thread and the thread that made it (the plant's, which hands it the states) are pinned to the CPU that thread
  was on: the controller then runs while the plant's thread sleeps to its deadline, on the same CPU (a wake-up
  without an interprocessor interrupt), and a pause of that vCPU by the hypervisor (1.7-3.8 ms, 1-26 times a second
  on the project's VMs) pauses the plant too - the plant's own stall, which does not count against its peers -
  where on another vCPU it made the controller's answers late while the plant ticked on. Measured beside 2 busy
  processes (5 runs of 20 s): unpinned 421 late steps in 80000 (and a child process 1016 in 100000), pinned 0 in
  100000, as the built-in; quiet, the loop's CPU 1.13x the built-in's against 1.37-1.41x for the child process
  (docs/performance.md). The other threads of the process (the middleware's) are left free;
- while the thread is behind (a state unanswered for :data:`BEHIND_S`), Python's thread switch interval is
  :data:`SWITCH_S`: a controller that spins in Python hands the interpreter back to the plant's thread within that
  time (the default 5 ms would let it hold the tick for 5 ms at a time); on time, the default, whose forced
  switches are rarer. A controller that sleeps or blocks in a system call holds nothing.

What a thread cannot do that a process can: stop a controller that blocks inside C code *holding* the interpreter
lock (an extension that never releases it). A thread that has not ended at :meth:`~ControllerThread.close` is
left (a daemon: it ends with the process) and named in the node's log; ``controller_isolation: process`` puts
such a controller in a process of its own, at the cost measured in docs/performance.md.
"""

from __future__ import annotations

import os
import queue
import sys
import threading
import time
from collections import deque

from nsbc_controller.controller import CommandParts
from nsbc_controller.errors import ControllerLoadError, ControllerRuntimeError
from shake_table_graph.cpu import pin_here
from shake_table_graph.intra import SWITCH_S

#: How long the thread may take to make the controller [s] (imports, a feed-forward of a long record).
READY_S = 60.0
#: How long the thread has to end (its controller's ``close()``) at :meth:`ControllerThread.close` [s].
STOP_S = 0.5
#: A state unanswered this long puts the controller behind [s] (two periods at 1 kHz).
BEHIND_S = 2e-3


class ControllerThread:
    """A controller of the contract answering on a thread of its own (module docstring).

    The interface is :class:`~nsbc_controller.controller_process.ControllerProcess`'s: :meth:`send` a state,
    :meth:`poll` the answers, :meth:`fileno` to wait on, :meth:`close`; ``steps``, ``diagnostic_names`` and
    ``failure`` as there.

    Parameters
    ----------
    spec : str
        The controller (``nsbc_controller.registry``: a file or an entry point).
    context_args : tuple
        The arguments of :func:`~nsbc_controller.contract.make_context` (reference, dt, model, mode, params,
        highpass_hz).
    ready_timeout : float
        How long to wait for the thread to make the controller [s].
    controller : ContractController, optional
        A controller made already, which answered the states before ``next_step`` in the plant's thread (one that
        took longer than its period there, ``nsbc_controller.node``): the thread answers with it from there on.
    next_step, last_acc : int, float
        With ``controller``: the step it answers next and the acceleration it was last given.

    Raises
    ------
    ControllerLoadError
        The controller could not be made (the registry's message), or was not within ``ready_timeout``.
    """

    def __init__(self, spec: str, context_args: tuple, ready_timeout: float = READY_S, controller=None,
                 next_step: int = 0, last_acc: float = 0.0) -> None:
        self.name = spec
        self.diagnostic_names: tuple[str, ...] | None = None
        self.failure: tuple[int, str] | None = None     # (step, reason) once the controller failed
        self.steps = 0
        self._states: queue.SimpleQueue = queue.SimpleQueue()
        self._answers: deque = deque()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)           # a loop that does not drain never blocks the thread
        self._closed = False
        self._expected = False                           # the loop waits on the pipe (expect)
        self._sent = 0                                   # states sent (by the loop), and handled (by the thread)
        self._handled = 0
        self._sent_at: deque = deque()                   # (index, when) of the states sent and not yet handled
        self._normal_switch = sys.getswitchinterval()
        self._behind = False
        self._made = threading.Event()
        self._load_error: str | None = None
        self._cpu, self._affinity = pin_here()
        self._next_step, self._last_acc = next_step, last_acc
        self._thread = threading.Thread(target=self._serve, args=(spec, context_args, controller), daemon=True,
                                        name=f'controller {spec}')
        self._thread.start()
        if not self._made.wait(ready_timeout):
            self.close()
            raise ControllerLoadError(f'controller {spec}: not made within {ready_timeout:g} s')
        if self._load_error is not None:
            self.close()
            raise ControllerLoadError(self._load_error)

    # -- the loop's side, each step ---------------------------------------------------------------------
    def fileno(self) -> int:
        """The pipe that becomes readable when an answer (or a failure) is there, once :meth:`expect` was called;
        -1 once closed."""
        return self._wake_r if not self._closed else -1

    def expect(self) -> bool:
        """The loop is about to wait on :meth:`fileno`: from now until the next :meth:`poll` the thread wakes it.
        True when an answer is already there (do not wait). The flag is set before the deque is looked at, and the
        thread appends before it looks at the flag: one of the two sees the other (the interpreter lock orders
        them), so no answer is missed."""
        self._expected = True
        return bool(self._answers) or self.failure is not None

    def send(self, step: int, acceleration: float, displacement: float, command: float, disturbance: float) -> None:
        """Hand the state of ``step`` to the thread (never waits). A negative ``step`` is a warm-up state
        (``-1 - its index``), answered with its own command and the controller not stepped."""
        sent_at = self._sent_at
        if sent_at and self._handled == self._sent:
            sent_at.clear()                        # all handled: none of them is the oldest unanswered
        sent_at.append((self._sent, time.perf_counter()))
        self._sent += 1
        self._states.put((step, acceleration, displacement, command, disturbance))

    def poll(self, readable: bool = False) -> list[tuple[int, CommandParts, int]]:
        """The answers made since the last call, oldest first, as ``(step, parts, stamp_ns)`` (the wall time the
        thread answered at: the answer's ``header.stamp``). Cheap when nothing has arrived. A failure of the
        controller is in :attr:`failure` afterwards."""
        answers = self._answers
        if self._handled != self._sent or self._behind:     # (on time, nothing more to look at)
            self._look_behind()
        if not answers and not readable:
            return []
        if self._expected or readable:
            self._expected = False
            try:
                os.read(self._wake_r, 65536)
            except (BlockingIOError, OSError):
                pass
        out = []
        while answers:
            out.append(answers.popleft())
        return out

    def _look_behind(self) -> None:
        """Behind: a state unanswered for :data:`BEHIND_S`; the short switch interval while it is, the process's
        own when it is not."""
        sent_at, handled = self._sent_at, self._handled
        while sent_at and sent_at[0][0] < handled:
            sent_at.popleft()
        if sent_at:
            if not self._behind and time.perf_counter() - sent_at[0][1] > BEHIND_S:
                self._behind = True               # spinning, sleeping or blocked: the plant's thread comes first
                sys.setswitchinterval(SWITCH_S)
        elif self._behind:
            self._behind = False
            sys.setswitchinterval(self._normal_switch)

    def close(self) -> None:
        """End the thread (its controller's ``close()``), waiting up to :data:`STOP_S`; a thread held by its
        controller is left to end with the process (named on standard error). Bounded."""
        if self._closed:
            return
        self._closed = True
        self._states.put(None)
        self._thread.join(STOP_S)
        if self._behind and not self._thread.is_alive():
            sys.setswitchinterval(self._normal_switch)
        if self._affinity is not None:
            try:
                os.sched_setaffinity(0, self._affinity)   # the caller's thread as it was
            except OSError:
                pass
        if self._thread.is_alive():
            print(f'controller {self.name}: its thread did not end within {STOP_S:g} s (held in its update); left '
                  'to end with the process', file=sys.stderr)
        for fd in (self._wake_r, self._wake_w):
            os.close(fd)

    # -- the thread --------------------------------------------------------------------------------------
    def _wake(self) -> None:
        """After an answer (or a failure) is there: the byte that wakes a loop waiting for it (only then)."""
        if not self._expected:
            return
        try:
            os.write(self._wake_w, b'a')
        except (BlockingIOError, OSError):
            pass                          # the loop is behind in draining (it reads the deque), or closed

    def _serve(self, spec: str, context_args: tuple, controller=None) -> None:
        """Make the controller (unless given one), then answer every state in order until told to stop."""
        from nsbc_controller import registry
        from nsbc_controller.contract import make_context
        if self._cpu is not None:
            try:
                os.sched_setaffinity(0, {self._cpu})      # beside the plant's thread (module docstring)
            except OSError:
                pass
        try:
            if controller is None:
                controller = registry.make(spec, make_context(*context_args))
        except Exception as err:                         # the registry's message names the controller
            self._load_error = (str(err) if isinstance(err, ControllerLoadError)
                                else f'controller {spec}: {type(err).__name__}: {err}')
            self._made.set()
            return
        self.steps = controller.steps
        self._made.set()
        states = self._states
        while True:
            item = states.get()
            if item is None:
                break
            if self.failure is None:
                self._handle(spec, controller, item)
            self._handled += 1               # (only this thread writes it) answered, skipped or failed: not behind
        try:
            controller.close()
        except Exception as err:                          # noqa: BLE001 - reported, the run is over
            print(f'controller {spec}: close() raised {type(err).__name__}: {err}', file=sys.stderr)

    def _handle(self, spec: str, controller, item: tuple) -> None:
        """Answer one state (a warm-up state as it is, a duplicate not at all), or note the controller's failure."""
        k, acc, disp, cmd, dist = item
        if k < 0:                                         # a warm-up state: answered as it is
            self._answers.append((k, CommandParts(cmd, 0.0, 0.0, 0.0, 0.0, 0.0, ()), time.time_ns()))
            self._wake()
            return
        if k < self._next_step:
            return                                        # a duplicate: answered already
        try:
            while self._next_step < k:                    # missing states: keep the filters in step
                controller.update(self._next_step, self._last_acc)
                self._next_step += 1
            parts = controller.update(k, acc, disp, cmd, dist)
        except ControllerRuntimeError as err:
            self.failure = (k, str(err))
            self._wake()
            return
        except Exception as err:                          # noqa: BLE001 - the contract wraps the user's; named
            self.failure = (k, f'controller {spec} failed at step {k}: {type(err).__name__}: {err}')
            self._wake()
            return
        self._next_step, self._last_acc = k + 1, acc
        if self.diagnostic_names is None and controller.diagnostic_names is not None:
            self.diagnostic_names = tuple(controller.diagnostic_names)   # before the first answer is taken
        self._answers.append((k, parts, time.time_ns()))
        self._wake()
