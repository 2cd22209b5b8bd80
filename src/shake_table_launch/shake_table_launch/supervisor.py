"""Supervising the node processes of a graph run: every wait bounded, every failure named.

The launcher (``shake_table_launch.launch``) starts the nodes - one process each, or the grouped launch's two -
and :class:`Supervisor` follows them and the run's ``/experiment/status`` (of this run only: its ``run`` tag)
until every process has ended:

* a process that dies (a non-zero status) before the run has ended is named at once, with its last log lines -
  the statuses it follows can reach this process seconds late on a busy domain (DDS discovery), so the
  processes' own exit statuses are what counts; the run ends within
  ``FAULT_GRACE_S``: the plant's own interlocks end a running run (a lost peer, the watchdog, a silent recorder),
  and whatever is still up then is stopped;
* a process still up ``END_GRACE_S`` after FINISHED or ABORTED is stopped and named;
* "stopped" is SIGINT, then SIGKILL ``KILL_AFTER_S`` later;
* SIGINT/SIGTERM of the launcher goes to the plant: before the run it ends the run at once (ABORTED,
  ``<SIGNAL> received before the run started``), during the run it ramps the table to neutral and ends it; the
  other nodes follow the plant's status; a second signal stops every node at once - except while the table is
  being ramped to neutral, which no signal cuts (it is answered with a line saying so; ``SIGNAL_GRACE_S`` bounds
  the wait);
* when the plant's process has ended without reporting the end of the run, the others are stopped;
* a run that has not started ``START_BOUND_S`` after the plant's peer timeout, or whose plant falls silent for
  ``STATUS_SILENCE_S`` while running, is stopped.

The nodes run in their own process groups, so a terminal's Ctrl-C reaches the launcher only.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

#: After a node died mid-run, how long the plant may take to end the run by itself [s].
FAULT_GRACE_S = 2.0
#: After FINISHED or ABORTED, how long the nodes may take to exit (the recorder drains for up to 5 s) [s]; after a
#: run that never took a step, which has nothing to drain.
END_GRACE_S, UNSTARTED_GRACE_S = 10.0, 1.0
#: Exit status with which the plant ends a run it has reported (finished, limit, peers, watchdog, signal, target).
PLANT_ENDS = (0, 3, 4, 5, 6, 7)
#: After SIGINT, how long before SIGKILL [s].
KILL_AFTER_S = 3.0
#: After a signal was passed to the plant, how long the ramp to neutral and the end may take [s].
SIGNAL_GRACE_S = 30.0
#: The longest silence of a running plant's status (it is published every second) [s].
STATUS_SILENCE_S = 5.0
#: How much longer than the plant's peer timeout the run may take to start [s].
START_BOUND_S = 15.0
#: Exit status of a run whose node process died or hung (the plant's "lost node"), and of a parameter error.
EXIT_LOST_NODE, EXIT_USAGE = 5, 2


@dataclass
class Supervision:
    """What the supervisor saw of one run."""

    codes: dict[str, int] = field(default_factory=dict)      # exit status of every process (< 0: its signal)
    cpu: dict[str, float] = field(default_factory=dict)      # CPU seconds of every process
    started: bool = False                                    # the plant reported RUNNING
    ended: str = ''                                          # the plant's final state ('finished', 'aborted')
    reason: str = ''                                         # and its reason, as the plant's status said it
    step: int = 0                                            # the last step the plant reported
    fault: str = ''                                          # what went wrong that the plant did not report
    exit_code: int = 0                                       # the run's exit status when ``fault`` is set
    stopped: dict[str, str] = field(default_factory=dict)    # process -> why the supervisor had to stop it
    log_tails: dict[str, str] = field(default_factory=dict)  # last log lines of the processes that failed
    answering: dict[str, list[str]] = field(default_factory=dict)   # answer topic -> its publishers at the start


def log_tail(path: Path, lines: int = 12) -> str:
    """The last ``lines`` lines of a node's log (empty when there is none)."""
    try:
        text = path.read_text(errors='replace')
    except OSError:
        return ''
    return '\n'.join(text.splitlines()[-lines:])


class Supervisor:
    """Follows the processes of one run (module docstring).

    Parameters
    ----------
    procs : dict
        Process name -> ``subprocess.Popen`` (each in its own process group).
    logs : dict
        Process name -> its log file.
    plant : str
        The process that holds the table plant (``table_plant``, or ``loop`` in the grouped launch).
    run_id : str
        The run's identity: only its status counts.
    peer_timeout : float
        The plant's wait for its peers [s].
    progress : callable, optional
        ``progress(step, total)`` on every status of the run.
    """

    def __init__(self, procs: dict[str, subprocess.Popen], logs: dict[str, Path], plant: str, run_id: str,
                 peer_timeout: float, progress: Callable[[int, int], None] | None = None) -> None:
        self.procs = procs
        self.logs = logs
        self.plant = plant
        self.run_id = run_id
        self.peer_timeout = peer_timeout
        self.progress = progress
        self.result = Supervision()
        self._by_pid = {p.pid: name for name, p in procs.items()}
        self._t0 = time.monotonic()
        self._status_at = self._t0
        self._ended_at: float | None = None
        self._fault_at: float | None = None
        self._signalled_at: float | None = None
        self._sigint_at: dict[str, float] = {}
        self._killed: set[str] = set()
        self._expected_exits = False      # a stop was asked for: exits are not faults
        self._signal_name = ''
        self._signals_answered = 0
        self._plant_gone_at: float | None = None

    # -- the status of the run --------------------------------------------------------------------------
    def on_status(self, msg) -> None:
        """An ``ExperimentStatus`` of this run."""
        self._status_at = time.monotonic()
        r = self.result
        r.step = int(msg.step)
        if msg.state == 1:
            r.started = True
        elif msg.state in (2, 3) and not r.reason:
            r.reason = str(msg.reason)
            if not r.ended:
                r.ended = 'finished' if msg.state == 2 else 'aborted'
                self._ended_at = self._status_at
        if self.progress is not None and msg.total_steps:
            self.progress(int(msg.step), int(msg.total_steps))

    # -- the processes ----------------------------------------------------------------------------------
    def _alive(self) -> list[str]:
        return [name for name in self.procs if name not in self.result.codes]

    def _reap(self) -> list[tuple[str, int]]:
        """Collect the processes that have exited (wait4: with their CPU time)."""
        out = []
        while True:
            try:
                pid, status, usage = os.wait4(-1, os.WNOHANG)
            except ChildProcessError:
                break
            if pid == 0:
                break
            name = self._by_pid.get(pid)
            if name is None:
                continue
            code = os.waitstatus_to_exitcode(status)
            self.result.codes[name] = code
            self.procs[name].returncode = code
            self.result.cpu[name] = usage.ru_utime + usage.ru_stime
            out.append((name, code))
        return out

    def _stop(self, names, why: str) -> None:
        """SIGINT now, SIGKILL ``KILL_AFTER_S`` later (see :meth:`_escalate`)."""
        now = time.monotonic()
        for name in names:
            if name in self.result.codes or name in self._sigint_at:
                continue
            self._sigint_at[name] = now
            if why:
                self.result.stopped[name] = why
            try:
                self.procs[name].send_signal(signal.SIGINT)
            except ProcessLookupError:
                pass

    def _escalate(self, now: float) -> None:
        for name, t in self._sigint_at.items():
            if name not in self.result.codes and name not in self._killed and now - t > KILL_AFTER_S:
                self._killed.add(name)
                if name in self.result.stopped:
                    self.result.stopped[name] += f'; did not stop within {KILL_AFTER_S:g} s of SIGINT: killed'
                print(f'shake-table run: {name} did not stop within {KILL_AFTER_S:g} s of SIGINT: killing it',
                      file=sys.stderr)
                try:
                    self.procs[name].kill()
                except ProcessLookupError:
                    pass

    def _fault(self, text: str, code: int, culprit: str | None = None) -> None:
        r = self.result
        if r.fault:
            return
        r.fault = text
        r.exit_code = code
        self._fault_at = time.monotonic()
        print(f'shake-table run: {text}', file=sys.stderr)
        if culprit is not None:
            tail = log_tail(self.logs[culprit])
            r.log_tails[culprit] = tail
            if tail:
                print(f'  last lines of {self.logs[culprit]}:\n' + '\n'.join('    ' + line
                                                                           for line in tail.splitlines()),
                      file=sys.stderr)

    # -- one look at everything -------------------------------------------------------------------------
    def step(self, stop) -> bool:
        """Take one look (about every 0.1 s); False once every process has ended."""
        r = self.result
        now = time.monotonic()
        self._handle_stop(stop, now)
        for name, code in self._reap():
            if name == self.plant and code in PLANT_ENDS and not r.ended:
                # The plant ended the run and said why (its status may still be on its way to this process).
                r.ended = 'finished' if code == 0 else 'aborted'
                self._ended_at = now
                continue
            if r.ended or self._expected_exits or name in self._sigint_at:
                continue
            if code == 0 and name != self.plant:
                continue        # a node ends by itself (status 0) only once it has seen the run end
            when = f'at step {r.step}' if r.started else 'before the run started'
            what = f'killed by {signal.Signals(-code).name}' if code < 0 else f'exited with status {code}'
            usage = code == EXIT_USAGE and not r.started
            self._fault(f'{name} {what} {when}', EXIT_USAGE if usage else EXIT_LOST_NODE, name)
        alive = self._alive()
        if not alive:
            return False
        if self.plant not in alive and not r.ended:     # nobody will end the run: the others are stopped
            if self._plant_gone_at is None:
                self._plant_gone_at = now
            elif now - self._plant_gone_at > FAULT_GRACE_S:  # (its last status may still be on its way)
                self._stop(alive, '')
        if self._fault_at is not None and now - self._fault_at > FAULT_GRACE_S and not r.ended:
            self._end_run(alive)                       # the plant did not end the run by itself
        if self._ended_at is not None:
            # The plant lingers and waits for its last messages to be acknowledged: it always gets END_GRACE_S.
            for name in alive:
                grace = END_GRACE_S if r.step > 0 or name == self.plant else UNSTARTED_GRACE_S
                if now - self._ended_at > grace:
                    self._stop([name], f'still up {grace:g} s after the run {r.ended}')
        if r.started and not r.ended and not self._fault_at and now - self._status_at > STATUS_SILENCE_S:
            self._fault(f'{self.plant} silent: no status for {now - self._status_at:.0f} s at step {r.step}',
                        EXIT_LOST_NODE, self.plant)
            self._stop(alive, '')
        if not r.started and not r.ended and not self._fault_at \
                and now - self._t0 > self.peer_timeout + START_BOUND_S:
            self._fault(f'the run did not start within {now - self._t0:.0f} s', EXIT_LOST_NODE, self.plant)
            self._stop(alive, '')
        self._escalate(now)
        return True

    def _end_run(self, alive: list[str]) -> None:
        """Have the run ended: the plant is signalled (it ramps the table to neutral, or ends a run that has not
        started) and the others follow its status; without a plant, every node is stopped."""
        if self.plant in alive:
            if self.plant not in self._sigint_at:
                self._sigint_at[self.plant] = time.monotonic() + SIGNAL_GRACE_S - KILL_AFTER_S
                self.procs[self.plant].send_signal(signal.SIGINT)
        else:
            self._stop(alive, '')

    def _handle_stop(self, stop, now: float) -> None:
        """The first signal goes to the plant, which ends the run - ramping the table to neutral if it is running,
        at once if it has not started - and the others follow its status; a second one stops every node."""
        if not stop:
            return
        alive = self._alive()
        if self._signalled_at is None:
            self._signalled_at = now
            self._signal_name = stop.signal_name
            self._signals_answered = stop.count
            self._expected_exits = True
            if self.plant in alive:
                self.procs[self.plant].send_signal(signal.Signals[stop.signal_name])
            else:
                self._stop(alive, '')
        elif not self.result.ended and now - self._signalled_at > SIGNAL_GRACE_S:
            self._stop(alive, '')
        elif stop.count > self._signals_answered:
            self._signals_answered = stop.count
            if self.result.started and not self.result.ended and self.plant in alive:
                # The table is being ramped to neutral: stopping the nodes now would cut the ramp (a jump of the
                # table) and the bag's record of it. The bound above still holds.
                print(f'shake-table run: {stop.signal_name} again: the table is being ramped to neutral; waiting '
                      f'for it (at most {SIGNAL_GRACE_S - (now - self._signalled_at):.0f} s more)', file=sys.stderr)
            else:
                self._stop(alive, '')

    def finish(self) -> Supervision:
        """The result, once every process has ended: a signal that ended a run whose plant never reported its end
        is the fault."""
        r = self.result
        if self._signal_name and not r.ended and not r.fault:
            r.fault = f'{self._signal_name} received' + ('' if r.started else ' before the run started')
            r.exit_code = 6
        return r
