"""``shake-table run --external``, driven as a user drives it: the run in one process, and each node it asks for
started by the command it prints (on this host, or on another test host: ``hosts.TwoHosts``)."""

from __future__ import annotations

import json
import shlex
import subprocess
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from conftest import ROOT
from fault_nodes import RunEndedFirst

SHAKE_TABLE = str(ROOT / 'scripts' / 'shake-table')
#: The example external controller node (docs/controllers.md).
EXTERNAL_CONTROLLER = ROOT / 'examples' / 'controllers' / 'external_node.py'


def start_run(args: Sequence[str], out: Path, wrap: Callable[[list[str]], list[str]] = list) -> subprocess.Popen:
    """``shake-table run ARGS --out OUT``, its output in ``OUT.log`` (``wrap``: e.g. into a test host)."""
    log = open(f'{out}.log', 'w')
    return subprocess.Popen(wrap([SHAKE_TABLE, 'run', *args, '--out', str(out)]), stdout=log,
                            stderr=subprocess.STDOUT, cwd=ROOT)


def printed_commands(run: subprocess.Popen, out: Path, count: int, timeout: float = 90.0) -> list[list[str]]:
    """The ``count`` start commands the run printed for its external nodes (``scripts/run-node ...``), waiting for
    them; fails at once, with the run's output, when the run ends first."""
    log = Path(f'{out}.log')
    deadline = time.monotonic() + timeout
    while True:
        text = log.read_text()
        lines = [line.strip() for line in text.splitlines() if 'scripts/run-node ' in line]
        if len(lines) >= count:
            return [shlex.split(line) for line in lines]
        if run.poll() is not None:
            raise AssertionError(f'the run ended (exit {run.returncode}) before printing {count} start commands:\n'
                                 f'{text[-4000:]}')
        if time.monotonic() > deadline:
            raise AssertionError(f'no {count} start commands printed within {timeout:g} s:\n{text[-4000:]}')
        time.sleep(0.1)


def wait_for_step(run: subprocess.Popen, out: Path, step: int, timeout: float = 90.0) -> int:
    """Wait until the run's progress line has passed ``step`` (it prints one about every second); the step.
    :class:`fault_nodes.RunEndedFirst` when the run ends first."""
    import re
    log = Path(f'{out}.log')
    deadline = time.monotonic() + timeout
    while True:
        text = log.read_text()
        steps = [int(m) for m in re.findall(r'step +(\d+) of', text)]
        if steps and steps[-1] >= step:
            return steps[-1]
        if run.poll() is not None:
            raise RunEndedFirst(f'the run ended before step {step} (exit {run.returncode}):\n{text[-4000:]}')
        if time.monotonic() > deadline:
            raise AssertionError(f'the run did not pass step {step} in {timeout:g} s:\n{text[-4000:]}')
        time.sleep(0.05)


def start_node(argv: list[str], log: Path, wrap: Callable[[list[str]], list[str]] = list) -> subprocess.Popen:
    """A node started by hand (the printed command), in the checkout as the user would, its output in ``log``."""
    return subprocess.Popen(wrap(argv), stdout=open(log, 'w'), stderr=subprocess.STDOUT, cwd=ROOT)


def external_controller(out: Path, wrap: Callable[[list[str]], list[str]] = list) -> subprocess.Popen:
    """The example external controller node for the run in ``out`` (``--controller external``)."""
    import sys
    return start_node([sys.executable, str(EXTERNAL_CONTROLLER), '--run', str(out)], Path(f'{out}.controller.log'),
                      wrap)


def finish(run: subprocess.Popen, out: Path, nodes: Sequence[subprocess.Popen] = (), timeout: float = 180.0) -> dict:
    """Wait (bounded) for the run and its hand-started nodes; the run's summary, with its exit status and output."""
    try:
        run.wait(timeout=timeout)
        for node in nodes:
            node.wait(timeout=30)
    finally:
        for proc in (run, *nodes):
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    text = Path(f'{out}.log').read_text()
    summary_file = out / 'summary.json'
    assert summary_file.is_file(), f'no summary.json (exit {run.returncode}):\n{text[-4000:]}'
    summary = json.loads(summary_file.read_text())
    summary['_exit'] = run.returncode
    summary['_output'] = text
    return summary
