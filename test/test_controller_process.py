"""A controller of the contract answering from a process of its own (nsbc_controller.controller_process): the
same answers as in the caller's process to the bit, its failures and its death reported, a hung one stopped within
a bound. No ROS: the loop's side is driven here by hand."""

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
from nsbc_controller.errors import ControllerLoadError
from nsbc_controller.linear_model import DiscreteAccelerationModel, PhysicalModel

pytestmark = pytest.mark.graph          # it starts processes
EXAMPLES = Path(__file__).resolve().parents[1] / 'examples' / 'controllers'
DT = 1e-3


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


def test_the_answers_from_the_process_equal_those_made_in_this_one() -> None:
    spec = str(EXAMPLES / 'nsbc_plugin.py')
    args = _context_args()
    local = registry.make(spec, make_context(*args))
    process = ControllerProcess(spec, args)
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


def test_a_controller_that_cannot_be_made_is_refused_with_its_message(tmp_path: Path) -> None:
    spec = _write(tmp_path, 'def make_controller(context):\n    raise ValueError("gain kp missing")\n')
    with pytest.raises(ControllerLoadError, match='make_controller raised ValueError: gain kp missing'):
        ControllerProcess(spec, _context_args())


def test_a_failing_answer_is_reported_with_the_step_and_no_answer_after_it(tmp_path: Path) -> None:
    spec = _write(tmp_path, '''
def make_controller(context):
    class Fails:
        def update(self, step, state):
            return float('nan') if step == 3 else 0.001
    return Fails()
''')
    process = ControllerProcess(spec, _context_args())
    try:
        got = []
        for k in range(6):
            process.send(k, 0.0, 0.0, 0.0, 0.0)
            got.extend(_answers(process) if k < 3 else [])
        deadline = time.monotonic() + 10.0
        while process.failure is None and time.monotonic() < deadline:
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
    spec = _write(tmp_path, f'''
import time
def make_controller(context):
    class Hangs:
        def update(self, step, state):
            {hang}
    return Hangs()
''')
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
