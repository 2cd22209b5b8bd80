"""Where the graph's threads run (shake_table_graph.cpu): pinning a thread, the CPU the launcher names for the
plant's clock and an external controller node of the same machine, the run's context naming it, and the example
node following it.

Every pin is made on a thread of the test's own (a pin holds only for the thread that makes it), so the test
process itself is never pinned.
"""

from __future__ import annotations

import importlib.util
import json
import os
import threading
from collections.abc import Callable
from pathlib import Path

import pytest

from shake_table_graph import cpu

pytestmark = [pytest.mark.unit,
              pytest.mark.skipif(not hasattr(os, 'sched_setaffinity'), reason='no CPU affinity on this platform')]
EXAMPLES = Path(__file__).resolve().parents[1] / 'examples' / 'controllers'
ALLOWED = os.sched_getaffinity(0) if hasattr(os, 'sched_getaffinity') else set()


def _on_a_thread(fn: Callable[[], object]) -> tuple[object, set[int]]:
    """``fn()`` on a new thread: (what it returned, that thread's affinity after it)."""
    out: dict = {}

    def run() -> None:
        try:
            out['value'] = fn()
            out['affinity'] = os.sched_getaffinity(0)
        except BaseException as err:  # noqa: BLE001 - raised again on the test's thread
            out['error'] = err

    thread = threading.Thread(target=run)
    thread.start()
    thread.join(10.0)
    assert not thread.is_alive()
    if 'error' in out:
        raise out['error']
    return out['value'], out['affinity']


def test_a_pin_holds_for_the_calling_thread_alone() -> None:
    target = max(ALLOWED)
    before, affinity = _on_a_thread(lambda: cpu.pin_thread(target))
    assert before == ALLOWED and affinity == {target}
    assert os.sched_getaffinity(0) == ALLOWED                  # the test's own thread as it was


@pytest.mark.parametrize('target', [-1, 4096], ids=['negative', 'not-allowed'])
def test_a_cpu_the_process_may_not_run_on_is_refused_and_nothing_changes(target: int) -> None:
    value, affinity = _on_a_thread(lambda: cpu.pin_thread(target))
    assert value is None and affinity == ALLOWED


def test_pin_here_pins_to_the_cpu_the_thread_is_on() -> None:
    (here, before), affinity = _on_a_thread(cpu.pin_here)
    assert here in ALLOWED and before == ALLOWED and affinity == {here}


@pytest.mark.parametrize(('allowed', 'named'), [({0, 2, 5}, 5), ({1, 0}, 1), ({3}, None)],
                         ids=['three-the-last', 'two-the-last', 'one-nothing-to-choose'])
def test_the_shared_cpu_is_the_last_allowed_and_none_with_one(monkeypatch: pytest.MonkeyPatch, allowed: set[int],
                                                              named: int | None) -> None:
    monkeypatch.setattr(os, 'sched_getaffinity', lambda pid: set(allowed))
    assert cpu.shared_cpu() == named


def test_the_machine_is_named_by_its_boot_and_unnamed_without_one(monkeypatch: pytest.MonkeyPatch,
                                                                  tmp_path: Path) -> None:
    if cpu.BOOT_ID.is_file():
        assert cpu.machine_id() == cpu.BOOT_ID.read_text().strip() != ''
    monkeypatch.setattr(cpu, 'BOOT_ID', tmp_path / 'absent')
    assert cpu.machine_id() == ''


@pytest.mark.parametrize('named', [1, None], ids=['a-cpu', 'none'])
def test_the_runs_context_names_the_plants_clock_cpu_and_this_machine(tmp_path: Path, named: int | None) -> None:
    from shake_table_experiment.case import Case
    from shake_table_launch.launch import write_controller_context
    case = Case(mode='nde', window=(0.0, 1.0), controller='external')
    write_controller_context(case, case.reference().acceleration, tmp_path, 'r1', 'wall', named)
    context = json.loads((tmp_path / 'controller_context.json').read_text())
    if named is None:
        assert context['cpu'] is None
    else:
        assert context['cpu'] == {'index': 1, 'boot_id': cpu.machine_id()}


def _example_node():
    pytest.importorskip('rclpy')
    spec = importlib.util.spec_from_file_location('external_node_example', EXAMPLES / 'external_node.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_example_node_runs_on_the_named_cpu_of_its_own_machine_only() -> None:
    node = _example_node()
    target = max(ALLOWED)
    said, affinity = _on_a_thread(lambda: node.run_beside_the_plant({'cpu': {'index': target,
                                                                            'boot_id': cpu.machine_id()}}))
    assert said == f"on CPU {target}, the plant's clock" and affinity == {target}
    for context, expected in [({'cpu': None}, 'the run names no CPU'), ({}, 'the run names no CPU'),
                              ({'cpu': {'index': target, 'boot_id': 'another-machine'}}, 'another machine')]:
        said, affinity = _on_a_thread(lambda: node.run_beside_the_plant(context))
        assert said.startswith(expected) and affinity == ALLOWED, (context, said)
    said, affinity = _on_a_thread(lambda: node.run_beside_the_plant({'cpu': {'index': 4096,
                                                                            'boot_id': cpu.machine_id()}}))
    assert said.startswith('cannot run on CPU 4096') and affinity == ALLOWED, said
