"""A controller of the contract answering from a process of its own (nsbc_controller.controller_process) or a
thread of its own (nsbc_controller.controller_thread): the same answers as in the caller's thread to the bit, the
warm-up's states answered without a step, its failures and a process's death reported, a hung one never blocking
the sender and stopped (a process) or left (a thread) within a bound. No ROS: the loop's side is driven here by
hand."""

from __future__ import annotations

import os
import select
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from nsbc_controller import registry
from nsbc_controller.contract import ControllerModel, make_context
from nsbc_controller.controller_process import ControllerProcess
from nsbc_controller.controller_thread import ControllerThread
from nsbc_controller.errors import ControllerLoadError
from nsbc_controller.linear_model import DiscreteAccelerationModel, PhysicalModel

pytestmark = pytest.mark.graph          # it starts processes
EXAMPLES = Path(__file__).resolve().parents[1] / 'examples' / 'controllers'
DT = 1e-3
#: Both ways of answering from outside the plant's thread, with the same interface.
ISOLATIONS = pytest.mark.parametrize('isolation', [ControllerProcess, ControllerThread], ids=['process', 'thread'])


def _context_args(steps: int = 3000, params: dict | None = None) -> tuple:
    lin = DiscreteAccelerationModel.from_physical(PhysicalModel(), DT)
    reference = np.sin(2 * np.pi * 2.0 * DT * np.arange(steps))
    model = ControllerModel(tuple(float(v) for v in lin.num_s), tuple(float(v) for v in lin.den_s), 0.0)
    return reference, DT, model, 'nde', params or {}, None


def _answers(process: ControllerProcess, timeout: float = 10.0) -> list:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = process.poll()
        if got or process.failure is not None:
            return got
        if process.expect():               # the loop's protocol: told before it waits on the descriptor
            continue
        readable, _, _ = select.select([process.fileno()], [], [], 0.05) if process.fileno() >= 0 else ([], 0, 0)
        if readable:
            got = process.poll(readable=True)
            if got or process.failure is not None:
                return got
    raise AssertionError(f'no answer within {timeout} s')


def _write(tmp_path: Path, body: str) -> str:
    path = tmp_path / 'controller.py'
    path.write_text(body)
    return str(path)


def _hanging(tmp_path: Path, hang: str) -> str:
    """A controller file whose update hangs with ``hang`` (its body) at the first step."""
    return _write(tmp_path, f'''
import os, time
def make_controller(context):
    class Hangs:
        def update(self, step, state):
            {hang}
    return Hangs()
''')


@ISOLATIONS
def test_the_answers_from_the_process_equal_those_made_in_this_one(isolation) -> None:
    spec = str(EXAMPLES / 'nsbc_plugin.py')
    args = _context_args()
    local = registry.make(spec, make_context(*args))
    process = isolation(spec, args)
    try:
        rng = np.random.default_rng(7)
        states = [(k, float(rng.normal()), float(rng.normal()) * 1e-3, 0.0, 0.0) for k in range(1500)]
        got = []
        for k, acc, disp, cmd, dist in states:
            if k == 700:                   # a state lost on the way: both keep their filters in step
                continue
            process.send(k, acc, disp, cmd, dist)
            got.extend(_answers(process))
        assert [k for k, *_ in got] == [k for k, *_ in states if k != 700]
        last_acc = 0.0
        for (k, acc, disp, cmd, dist), (answered, parts, _) in zip([s for s in states if s[0] != 700], got):
            if k == 701:
                local.update(700, last_acc)
            assert parts == local.update(k, acc, disp, cmd, dist), k
            last_acc = acc
        assert process.diagnostic_names == local.diagnostic_names and process.failure is None
    finally:
        process.close()


def test_a_thread_adopting_a_controller_mid_run_answers_as_the_caller_would_have_on() -> None:
    """The controller node moves a controller too slow for the plant's thread to a thread of its own mid-run
    (nsbc_controller.node): the thread answers from the next step with that controller, as it stands, and keeps
    its filters in step over a lost state - bit-equal to the controller stepped on in this thread."""
    spec = str(EXAMPLES / 'nsbc_plugin.py')
    args = _context_args()
    moved, local = registry.make(spec, make_context(*args)), registry.make(spec, make_context(*args))
    rng = np.random.default_rng(11)
    states = [(k, float(rng.normal()), float(rng.normal()) * 1e-3, 0.0, 0.0) for k in range(800)]
    for k, acc, disp, cmd, dist in states[:300]:                   # answered in the caller's thread
        assert moved.update(k, acc, disp, cmd, dist) == local.update(k, acc, disp, cmd, dist)
    thread = ControllerThread(spec, args, controller=moved, next_step=300, last_acc=states[299][1])
    try:
        got = []
        for k, acc, disp, cmd, dist in states[300:]:
            if k == 301:                   # a state lost on the way
                continue
            thread.send(k, acc, disp, cmd, dist)
            got.extend(_answers(thread))
        assert [k for k, *_ in got] == [k for k, *_ in states[300:] if k != 301]
        for (answered, parts, _), (k, acc, disp, cmd, dist) in zip(got, [s for s in states[300:] if s[0] != 301]):
            if k == 302:
                local.update(301, states[300][1])
            assert parts == local.update(k, acc, disp, cmd, dist), k
        assert thread.failure is None
    finally:
        thread.close()


@ISOLATIONS
def test_the_warmups_states_are_answered_with_their_command_and_the_controller_not_stepped(isolation) -> None:
    """A warm-up state (step -1 - its index) is answered at once with the state's own command; the run that
    follows is answered as if there had been no warm-up."""
    spec = str(EXAMPLES / 'nsbc_plugin.py')
    args = _context_args()
    local = registry.make(spec, make_context(*args))
    process = isolation(spec, args)
    try:
        for i in range(50):
            process.send(-1 - i, 0.3, 0.01, 0.002, 0.0)
            [(k, parts, _)] = _answers(process)
            assert k == -1 - i and parts.command == 0.002 and parts.feedback == 0.0 and parts.diagnostics == ()
        assert process.diagnostic_names is None, 'no update yet'
        for k in range(20):
            process.send(k, 0.1 * k, 0.0, 0.0, 0.0)
            [(answered, parts, _)] = _answers(process)
            assert answered == k and parts == local.update(k, 0.1 * k, 0.0, 0.0, 0.0), k
    finally:
        process.close()


@ISOLATIONS
def test_a_controller_that_cannot_be_made_is_refused_with_its_message(tmp_path: Path, isolation) -> None:
    spec = _write(tmp_path, 'def make_controller(context):\n    raise ValueError("gain kp missing")\n')
    with pytest.raises(ControllerLoadError, match='make_controller raised ValueError: gain kp missing'):
        isolation(spec, _context_args())


@ISOLATIONS
def test_a_failing_answer_is_reported_with_the_step_and_no_answer_after_it(tmp_path: Path, isolation) -> None:
    spec = _write(tmp_path, '''
def make_controller(context):
    class Fails:
        def update(self, step, state):
            return float('nan') if step == 3 else 0.001
    return Fails()
''')
    process = isolation(spec, _context_args())
    try:
        got = []
        for k in range(6):
            process.send(k, 0.0, 0.0, 0.0, 0.0)
            got.extend(_answers(process) if k < 3 else [])
        deadline = time.monotonic() + 10.0
        while process.failure is None and time.monotonic() < deadline:
            if not process.expect():
                select.select([process.fileno()], [], [], 0.05)
            got.extend(process.poll(readable=True))
        assert [k for k, *_ in got] == [0, 1, 2]
        step, reason = process.failure
        assert step == 3 and 'at step 3' in reason and 'controller.py' in reason, process.failure
    finally:
        process.close()


def test_the_death_of_the_process_is_reported(tmp_path: Path) -> None:
    spec = _write(tmp_path, '''
import os
def make_controller(context):
    class Dies:
        def update(self, step, state):
            if step == 2:
                os._exit(3)
            return 0.0
    return Dies()
''')
    process = ControllerProcess(spec, _context_args())
    try:
        for k in range(3):
            process.send(k, 0.0, 0.0, 0.0, 0.0)
        deadline = time.monotonic() + 10.0
        while process.failure is None and time.monotonic() < deadline:
            if process.fileno() >= 0:
                select.select([process.fileno()], [], [], 0.05)
            process.poll(readable=True)
        assert process.failure is not None and 'exit 3' in process.failure[1], process.failure
        assert process.fileno() == -1          # nothing left to wait on: the loop does not spin on a closed pipe
    finally:
        process.close()


@pytest.mark.parametrize('hang', ['while True:\n                pass', 'time.sleep(30)'],
                         ids=['endless-loop', 'sleep'])
def test_a_hung_controller_is_killed_within_the_bound_and_never_blocks_the_sender(tmp_path: Path, hang: str) -> None:
    spec = _hanging(tmp_path, hang)
    process = ControllerProcess(spec, _context_args(steps=100_000))
    pid = process._proc.pid
    assert not os.get_blocking(process._state_w)     # else the loop below would wait on the hung child for ever
    for k in range(70_000):                   # more than the wake-up pipe holds: the sender never waits
        process.send(k, 0.0, 0.0, 0.0, 0.0)
    assert process.poll() == []
    process.close()                           # STOP_S for its close(), then killed
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)                       # gone and reaped


def test_the_process_ignores_the_terminals_signals(tmp_path: Path) -> None:
    """Ctrl-C reaches the whole process group: the run is ended by the plant (the interlock), not by the
    controller's process dying under it."""
    process = ControllerProcess(str(EXAMPLES / 'nsbc_plugin.py'), _context_args())
    try:
        os.kill(process._proc.pid, signal.SIGINT)
        os.kill(process._proc.pid, signal.SIGTERM)
        process.send(0, 0.0, 0.0, 0.0, 0.0)
        assert [k for k, *_ in _answers(process)] == [0]
    finally:
        process.close()


HUNG_THREAD = """
import sys, time
from nsbc_controller.controller_thread import BEHIND_S, SWITCH_S, ControllerThread
sys.path.insert(0, {test_dir!r})
from test_controller_process import _context_args
thread = ControllerThread({spec!r}, _context_args(steps=100_000))
normal = sys.getswitchinterval()
for k in range(70_000):                  # more than a pipe holds: the sender never waits
    thread.send(k, 0.0, 0.0, 0.0, 0.0)
time.sleep(2 * BEHIND_S)
assert thread.poll() == [] and thread.failure is None
assert abs(sys.getswitchinterval() - SWITCH_S) < 1e-9 and SWITCH_S < normal, 'behind: the interpreter comes back sooner'
thread.close()
assert thread._thread.is_alive() and thread._thread.daemon, 'close() returned without the hung thread'
assert thread.fileno() == -1
print('closed, the thread left')
"""


@pytest.mark.parametrize('hang', ['while True:\n                pass', 'time.sleep(30)', 'os.read(os.pipe()[0], 1)'],
                         ids=['endless-loop', 'sleep', 'blocking-read'])
def test_a_hung_controller_thread_never_blocks_the_sender_and_the_process_still_exits(tmp_path: Path,
                                                                                    hang: str) -> None:
    """The thread hangs in its first update; the loop's thread goes on sending and polling (once the thread is
    behind, a spinning controller gives the interpreter back within the short switch interval), close() returns
    leaving the hung thread, and the process exits all the same (a daemon thread). In a process of its own: a
    thread left spinning would slow every test after it in this one."""
    import subprocess
    import sys
    spec = _hanging(tmp_path, hang)
    script = HUNG_THREAD.format(test_dir=str(Path(__file__).parent), spec=spec)
    done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and 'closed, the thread left' in done.stdout, (done.stdout, done.stderr)
    assert 'its thread did not end within 0.5 s' in done.stderr, done.stderr


def test_the_controller_thread_and_its_callers_run_pinned_to_one_cpu_and_the_caller_is_freed_after() -> None:
    """The plant's thread (here: this one) and the controller's are pinned to the CPU this one was on, so that a
    pause of that vCPU pauses both (docs/performance.md); close() gives this thread its affinity back."""
    before = os.sched_getaffinity(0)
    thread = ControllerThread(str(EXAMPLES / 'nsbc_plugin.py'), _context_args())
    try:
        if thread._cpu is None:
            pytest.skip('this platform cannot pin a thread (no sched_getcpu, or an affinity it may not set)')
        assert os.sched_getaffinity(0) == {thread._cpu}
        status = Path(f'/proc/self/task/{thread._thread.native_id}/status').read_text()
        allowed = next(line.split(':')[1].strip() for line in status.splitlines()
                       if line.startswith('Cpus_allowed_list'))
        assert allowed == str(thread._cpu), allowed
    finally:
        thread.close()
    assert os.sched_getaffinity(0) == before
