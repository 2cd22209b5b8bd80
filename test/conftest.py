"""Shared fixtures: paths, the JMA Kobe record from ../shared, an rclpy context."""

from __future__ import annotations

from pathlib import Path

import pytest

from shake_table_studies.campaign import kobe_ns_path

ROOT = Path(__file__).resolve().parents[1]
KOBE_NS = kobe_ns_path(ROOT)


@pytest.fixture(scope='session')
def kobe_ns() -> Path:
    """Path of the JMA Kobe NS record; skips when ../shared/data is absent (it is never copied here)."""
    if not KOBE_NS.is_file():
        pytest.skip(f'JMA Kobe record not found at {KOBE_NS} (../shared/data/records is not on this machine)')
    return KOBE_NS


@pytest.fixture
def growing_gain_case(tmp_path):
    """A 3 s NDE case of a plug-in whose diagnostic ``gain`` grows by 0.001 a step, limited to 1.5
    (``diagnostic.gain``): the limit trips at step 1502."""
    from dataclasses import replace

    from shake_table_experiment.case import Case
    path = tmp_path / 'growing.py'
    path.write_text('''
def make_controller(context):
    class Growing:
        def update(self, step, state):
            return {'command': 0.0, 'gain': 0.001 * step}
    return Growing()
''')
    case = Case(mode='nde', window=(0.0, 3.0), amplitude=0.5, controller=str(path))
    return replace(case, safety=case.safety.with_limit('diagnostic.gain', 1.5))


#: ``shake-table run`` options of the short lockstep runs that nodes started by hand must equal.
LOCKSTEP_RUN = ('--clock', 'lockstep', '--duration', '2')


@pytest.fixture(scope='session')
def plain_lockstep_run(tmp_path_factory) -> dict:
    """The default case, 2 s in lockstep (``LOCKSTEP_RUN``), every node started by the run: the summary (with
    ``_out``, its directory) that a run with nodes started by hand, on this host or another, must equal."""
    from external_runs import finish, start_run
    out = tmp_path_factory.mktemp('plain') / 'run'
    summary = finish(start_run(LOCKSTEP_RUN, out), out)
    assert summary['status'] == 'finished', summary['_output']
    summary['_out'] = out
    return summary


@pytest.fixture
def rclpy_context():
    """An initialised rclpy context for one test, shut down afterwards."""
    pytest.importorskip('rclpy')
    from shake_table_graph.runtime import Runtime
    with Runtime(handle_signals=False) as runtime:
        yield runtime.context


#: The test tiers (README "Tests"): every test carries exactly one.
TIERS = {
    'unit': 'pure cores and commands that start no DDS participant: ./scripts/test -m unit runs in under a minute',
    'graph': 'the real nodes on DDS, in-process or as processes, on the lockstep clock (deterministic)',
    'wallclock': 'the graph on the 1 kHz wall clock: timing-dependent, one process per node included',
}


def pytest_configure(config) -> None:
    for name, text in TIERS.items():
        config.addinivalue_line('markers', f'{name}: {text}')


def pytest_collection_modifyitems(config, items) -> None:
    """Every test is in exactly one tier, so that ``-m unit``, ``-m graph`` and ``-m wallclock`` split the suite."""
    wrong = []
    for item in items:
        tiers = {m.name for m in item.iter_markers() if m.name in TIERS}
        if len(tiers) != 1:
            wrong.append(f'{item.nodeid}: {sorted(tiers) or "no tier"}')
    if wrong:
        raise pytest.UsageError('each test needs exactly one tier marker (' + ', '.join(TIERS) + '):\n  '
                                + '\n  '.join(wrong))
