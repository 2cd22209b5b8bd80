"""A controller of the contract in a process of its own, joined to the loop's process by shared memory and pipes.

In the loop's process (``--launch grouped``) the plant publishes each state and the controller answers inside
that call (``shake_table_graph.intra``): a built-in's step is the project's own and bounded, but a controller of
the user's may be slow, hang in an endless loop or block, and in the plant's thread that would stop the tick and
the ramp to neutral with it. :class:`ControllerProcess` runs it in a child process instead, with the contract
unchanged (``ContractController`` there, as in the node or offline):

- the state of each step goes into a ring of :data:`SLOTS` slots of a shared ``memfd`` mapping, and one byte down
  a pipe wakes the child (a few microseconds, where a DDS hop to another process costs ~190 us a step);
- the child answers every state in order (the filters of a controller need every step), writes the answer into
  the answer ring and one byte up a second pipe, on which the loop's process waits with ``select`` between its
  ticks; control messages (ready, the diagnostics' names, a failure) go up the same pipe as framed JSON;
- the loop's process never waits on the child: it takes the answers that are there (:meth:`ControllerProcess.poll`)
  and a late one is late, stood in for and ended by the watchdog with the ramp, as for any peer.

The child ignores SIGINT and SIGTERM (the run is ended by the plant, through the interlock), dies with its parent
(``PR_SET_PDEATHSIG``) and is killed at :meth:`~ControllerProcess.close` if it does not stop within
:data:`STOP_S`. It inherits the loop process's priority. Its CPU time is its parent's once reaped (the
launcher's per-process figure, ``summary.json`` ``cpu_s``). Slots are written field by field and published by
a counter written last; on x86-64 (TSO) that order is what the reader sees, and the pipes' system calls are full
barriers as well.
"""

from __future__ import annotations

import json
import math
import mmap
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Sequence

from nsbc_controller.controller import CommandParts
from nsbc_controller.errors import ControllerLoadError, ControllerRuntimeError

#: Slots of each ring: a child this many steps behind has lost states (long past any watchdog).
SLOTS = 1024
#: The most diagnostics an answer may carry through the rings.
MAX_DIAGNOSTICS = 64
#: How long the child may take to load and make the controller [s] (imports, a feed-forward of a long record).
READY_S = 60.0
#: How long the child has to stop (its controller's ``close()``) before it is killed [s].
STOP_S = 0.5

#: The counters at the head of the mapping, read and written as whole aligned 8-byte words through a memoryview
#: (``struct.pack_into`` writes byte by byte: a reader saw a count half written, went back by thousands of
#: answers and published them again): states written (by the loop), answers and control messages (by the child).
_STATES, _ANSWERS, _MESSAGES = 0, 1, 2
_STATE = struct.Struct('<q4d')       # step, acceleration, displacement, command, disturbance
# step, when it was answered (wall ns), the six parts, the number of diagnostics, the diagnostics
_ANSWER = struct.Struct(f'<qq6dq{MAX_DIAGNOSTICS}d')
_STATES_AT = 64
_ANSWERS_AT = _STATES_AT + SLOTS * _STATE.size
_SIZE = _ANSWERS_AT + SLOTS * _ANSWER.size
_FRAME = struct.Struct('<I')         # a control message: b'j', its length, JSON (one write: < PIPE_BUF)
_MESSAGE_MAX = 3800


class ControllerProcess:
    """The parent side: a controller of the contract answering in a child process (module docstring).

    Parameters
    ----------
    spec : str
        The controller (``nsbc_controller.registry``: a file or an entry point).
    context_args : tuple
        The arguments of :func:`~nsbc_controller.contract.make_context` (reference, dt, model, mode, params,
        highpass_hz): the child makes the context and the controller from them.
    ready_timeout : float
        How long to wait for the child to make its controller [s].

    Raises
    ------
    ControllerLoadError
        The child could not make the controller (its message), or did not within ``ready_timeout``.
    """

    def __init__(self, spec: str, context_args: tuple, ready_timeout: float = READY_S) -> None:
        self.name = spec
        self.diagnostic_names: tuple[str, ...] | None = None
        self.failure: tuple[int, str] | None = None     # (step, reason) once the controller failed
        self._sent = self._taken = self._messages = 0
        self._buffer = b''
        self._closed = self._eof = False
        fd = os.memfd_create('shake-table-controller')
        try:
            os.ftruncate(fd, _SIZE)
            self._mem = mmap.mmap(fd, _SIZE)
            self._head = memoryview(self._mem).cast('B').cast('q')[:3]
            state_r, self._state_w = os.pipe()
            self._answer_r, answer_w = os.pipe()
            os.set_blocking(self._state_w, False)        # a stuck child never blocks the loop
            os.set_blocking(self._answer_r, False)
            child_fds = (fd, state_r, answer_w)
            self._proc = subprocess.Popen(
                [sys.executable, '-m', 'nsbc_controller.controller_process', *map(str, child_fds)],
                stdin=subprocess.PIPE, pass_fds=child_fds, close_fds=True)
        finally:
            os.close(fd)
        os.close(state_r)
        os.close(answer_w)
        try:
            self._proc.stdin.write(pickle.dumps((spec, context_args)))
            self._proc.stdin.close()
        except BrokenPipeError:
            pass
        ready = self._wait_ready(ready_timeout)
        self.steps = int(ready['steps'])

    def _wait_ready(self, timeout: float) -> dict:
        deadline = time.monotonic() + timeout
        while True:
            for message in self._read_messages():
                if 'error' in message:
                    self.close()
                    raise ControllerLoadError(message['error'])
                if message.get('ready'):
                    return message
            if self._proc.poll() is not None:
                code = self._proc.returncode
                self.close()
                raise ControllerLoadError(f'controller {self.name}: its process ended (exit {code}) before making '
                                          'the controller')
            left = deadline - time.monotonic()
            if left <= 0.0:
                self.close()
                raise ControllerLoadError(f'controller {self.name}: not made within {timeout:g} s in its process')
            select.select([self._answer_r], [], [], min(left, 0.1))

    # -- the loop's side, each step ---------------------------------------------------------------------
    def fileno(self) -> int:
        """The pipe that becomes readable when an answer (or a message, or the child's end) arrives; -1 once the
        child has ended."""
        return self._answer_r if not (self._closed or self._eof) else -1

    def expect(self) -> bool:
        """The loop is about to wait on :meth:`fileno`: the child writes a byte for every answer, so nothing to
        arrange; True when an answer is there already (the shared count)."""
        return self._head[_ANSWERS] > self._taken if not self._closed else False

    def send(self, step: int, acceleration: float, displacement: float, command: float, disturbance: float) -> None:
        """Hand the state of ``step`` to the child (never waits)."""
        i = self._sent
        _STATE.pack_into(self._mem, _STATES_AT + (i % SLOTS) * _STATE.size, step, acceleration, displacement,
                         command, disturbance)
        self._sent = i + 1
        self._head[_STATES] = i + 1
        try:
            os.write(self._state_w, b's')
        except (BlockingIOError, BrokenPipeError):
            pass                              # the child is behind (it reads the counter) or gone (poll says)

    def poll(self, readable: bool = False) -> list[tuple[int, CommandParts, int]]:
        """The answers that have arrived since the last call, oldest first, as ``(step, parts, stamp_ns)`` (the wall
        time the child answered at: the answer's ``header.stamp``, so that the hop it reports is the answer's).

        Cheap when nothing has arrived (one read of the shared counters). ``readable``: ``select`` found the pipe
        readable - the child may have ended, which only the pipe tells. A failure of the controller (or the end of
        its process) is in :attr:`failure` afterwards.
        """
        if self._closed:
            return []
        head = self._head
        answers, messages = head[_ANSWERS], head[_MESSAGES]
        if answers <= self._taken and messages == self._messages and not readable:
            return []
        for message in self._read_messages():
            if 'names' in message:
                self.diagnostic_names = tuple(message['names'])
            elif 'fault' in message and self.failure is None:
                self.failure = (int(message['step']), message['fault'])
        self._messages = messages
        out = []
        mem = self._mem
        for i in range(max(self._taken, answers - SLOTS), answers):   # (a ring overrun has lost the oldest)
            values = _ANSWER.unpack_from(mem, _ANSWERS_AT + (i % SLOTS) * _ANSWER.size)
            n = values[8]
            out.append((values[0], CommandParts(values[2], values[3], values[4], values[5], values[6], values[7],
                                                values[9:9 + n]), values[1]))
        self._taken = max(self._taken, answers)
        if self._eof and self.failure is None:
            code = self._proc.wait(timeout=STOP_S) if self._proc.poll() is None else self._proc.returncode
            self.failure = (self._taken, f'controller {self.name}: its process ended (exit {code}) during the run')
        return out

    def _read_messages(self) -> list[dict]:
        """Drain the pipe: the wake-up bytes are dropped, the control messages returned."""
        while True:
            try:
                chunk = os.read(self._answer_r, 65536)
            except BlockingIOError:
                break
            if not chunk:                       # the child's end of the pipe is closed: it has ended
                self._eof = True
                break
            self._buffer += chunk
        messages = []
        buf = self._buffer.replace(b'a', b'') if b'j' not in self._buffer else self._buffer
        while buf:
            at = buf.find(b'j')
            if at < 0:
                buf = b''
                break
            head = at + 1 + _FRAME.size
            if len(buf) < head:
                buf = buf[at:]
                break
            (length,) = _FRAME.unpack_from(buf, at + 1)
            if len(buf) < head + length:
                buf = buf[at:]
                break
            messages.append(json.loads(buf[head:head + length]))
            buf = buf[head + length:]
        self._buffer = buf
        return messages

    def close(self) -> None:
        """Stop the child: its controller's ``close()``, within :data:`STOP_S`, else it is killed. Bounded."""
        if self._closed:
            return
        self._closed = True
        try:
            os.write(self._state_w, b'q')
        except OSError:
            pass
        try:
            self._proc.wait(timeout=STOP_S)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(timeout=5.0)
        for fd in (self._state_w, self._answer_r):
            os.close(fd)
        self._head.release()
        self._mem.close()


# -- the child ------------------------------------------------------------------------------------------
def _send(fd: int, message: dict, head: memoryview | None = None) -> None:
    """A control message up the pipe (one write), then - with ``head`` - the count of messages bumped, so that
    the parent's cheap check sees it."""
    for key in ('error', 'fault'):
        if key in message and len(message[key]) > _MESSAGE_MAX:
            message[key] = message[key][:_MESSAGE_MAX] + ' ...'
    data = json.dumps(message).encode()
    os.write(fd, b'j' + _FRAME.pack(len(data)) + data)
    if head is not None:
        head[_MESSAGES] += 1


def _die_with_parent() -> None:
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)                   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _answer(mem: mmap.mmap, head: memoryview, answer_w: int, answered: int, k: int, parts: CommandParts) -> int:
    """The child's answer to state ``k`` into the answer ring, published by the count (written last) and one byte
    up the pipe; the new count."""
    diagnostics = parts.diagnostics
    n = len(diagnostics)
    _ANSWER.pack_into(mem, _ANSWERS_AT + (answered % SLOTS) * _ANSWER.size, k, time.time_ns(), parts.command,
                      parts.feedforward, parts.feedback, parts.model_acceleration, parts.nonlinear_signal,
                      parts.next_feedforward, n, *diagnostics, *((math.nan,) * (MAX_DIAGNOSTICS - n)))
    head[_ANSWERS] = answered + 1
    try:
        os.write(answer_w, b'a')
    except BlockingIOError:
        pass
    return answered + 1


def serve(fds: Sequence[int]) -> int:
    """The child's loop: make the controller, then answer every state in order until told to stop."""
    from nsbc_controller import registry
    from nsbc_controller.contract import make_context
    signal.signal(signal.SIGINT, signal.SIG_IGN)        # the plant ends the run; the parent ends this process
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _die_with_parent()
    mem_fd, state_r, answer_w = fds
    mem = mmap.mmap(mem_fd, _SIZE)
    head = memoryview(mem).cast('B').cast('q')[:3]
    spec, context_args = pickle.loads(sys.stdin.buffer.read())
    try:
        controller = registry.make(spec, make_context(*context_args))
    except Exception as err:                              # the registry's message names the controller
        _send(answer_w, {'error': str(err) if isinstance(err, ControllerLoadError) else
                         f'controller {spec}: {type(err).__name__}: {err}'})
        return 1
    _send(answer_w, {'ready': True, 'steps': controller.steps})
    pos = answered = 0
    next_step, last_acc = 0, 0.0
    names_sent = failed = False
    while True:
        wake = os.read(state_r, 4096)
        if not wake or b'q' in wake:
            break
        if failed:
            continue
        written = head[_STATES]
        while pos < written:
            if written - pos > SLOTS:
                failed = True
                _send(answer_w, {'fault': f'controller {spec} fell more than {SLOTS} steps behind the table',
                                 'step': next_step}, head)
                break
            k, acc, disp, cmd, dist = _STATE.unpack_from(mem, _STATES_AT + (pos % SLOTS) * _STATE.size)
            pos += 1
            if k < 0:                                     # a warm-up state (-1 - its index): answered as it is
                answered = _answer(mem, head, answer_w, answered, k, CommandParts(cmd, 0.0, 0.0, 0.0, 0.0, 0.0, ()))
                continue
            if k < next_step:
                continue                                  # a duplicate: answered already
            try:
                while next_step < k:                      # missing states: keep the filters in step
                    controller.update(next_step, last_acc)
                    next_step += 1
                parts = controller.update(k, acc, disp, cmd, dist)
            except ControllerRuntimeError as err:
                failed = True
                _send(answer_w, {'fault': str(err), 'step': k}, head)
                break
            next_step, last_acc = k + 1, acc
            if not names_sent and controller.diagnostic_names is not None:
                names_sent = True
                if len(controller.diagnostic_names) > MAX_DIAGNOSTICS:
                    failed = True
                    _send(answer_w, {'fault': f'controller {spec} answers {len(controller.diagnostic_names)} '
                                     f'diagnostics; at most {MAX_DIAGNOSTICS} in the loop', 'step': k}, head)
                    break
                _send(answer_w, {'names': list(controller.diagnostic_names)}, head)
            answered = _answer(mem, head, answer_w, answered, k, parts)
    try:
        controller.close()
    except Exception as err:                              # noqa: BLE001 - reported, the run is over
        print(f'controller {spec}: close() raised {type(err).__name__}: {err}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(serve([int(v) for v in sys.argv[1:4]]))
