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


@pytest.fixture(autouse=True)
def _a_unit_test_starts_no_process_and_no_participant(request, monkeypatch):
    """The unit tier's definition (``TIERS``), held: a unit test that starts a process or creates a ROS node fails,
    naming the tier it belongs to, so that the unit tier stays in-process and fast."""
    if request.node.get_closest_marker('unit') is None:
        return
    import multiprocessing.process
    import subprocess
    import sys

    def refused(what):
        def refuse(*args, **kwargs):
            raise AssertionError(f'a unit test {what}: mark it graph (test/conftest.py TIERS)')
        return refuse
    monkeypatch.setattr(subprocess.Popen, '_execute_child', refused('starts no process'))
    monkeypatch.setattr(multiprocessing.process.BaseProcess, 'start', refused('starts no process'))
    if 'rclpy.node' in sys.modules:
        monkeypatch.setattr(sys.modules['rclpy.node'].Node, '__init__', refused('creates no ROS node'))


@pytest.fixture
def rclpy_context():
    """An initialised rclpy context for one test, shut down afterwards."""
    pytest.importorskip('rclpy')
    from shake_table_graph.runtime import Runtime
    with Runtime(handle_signals=False) as runtime:
        yield runtime.context


#: The test tiers (README "Tests"): every test carries exactly one.
TIERS = {
    'unit': 'pure cores and commands in the test\'s own process, no DDS participant, no other process: '
            './scripts/test -m unit runs in under a minute',
    'graph': 'what starts processes, a DDS participant or a whole campaign: the real nodes on DDS (in-process or as '
             'processes) on the lockstep clock, Dask clusters, the commands as scripts; deterministic',
    'wallclock': 'the graph on the 1 kHz wall clock: timing-dependent, one process per node included',
}


def worker_domain(base: int, worker: str | None) -> int:
    """The ROS domain of a pytest-xdist worker (``gw0``, ``gw1``, ...): ``base`` + 20 (index + 1), wrapped into
    101-232, so that two workers of one test run never share a domain nor its lock, nor one of the domains their
    campaigns' Dask workers take (the next free ones from the worker's own + 1, ``engine.RosDomainPlugin``);
    ``base`` itself outside a worker."""
    if not worker or not worker.startswith('gw'):
        return base
    return 101 + (base - 101 + 20 * (1 + int(worker[2:]))) % 132


def pytest_configure(config) -> None:
    import os
    for name, text in TIERS.items():
        config.addinivalue_line('markers', f'{name}: {text}')
    _build_the_font_cache()
    worker = os.environ.get('PYTEST_XDIST_WORKER')
    if worker:
        # tmp_path is already the worker's own; the temporary directory stays the machine's, since the domain
        # locks in it (a run's, a Dask worker's) must be seen by every process of the machine
        os.environ['ROS_DOMAIN_ID'] = str(worker_domain(int(os.environ.get('ROS_DOMAIN_ID', '101')), worker))


def _build_the_font_cache() -> None:
    """Matplotlib's font cache, built here where it is missing (a new machine, a new interpreter's matplotlib):
    building it runs ``fc-list``, a process the unit tier refuses - the first plot of a unit test failed on a
    fresh machine, where every machine run before had the cache in ~/.cache/matplotlib."""
    try:
        import matplotlib
    except ImportError:
        return
    matplotlib.use('Agg')
    import matplotlib.font_manager  # noqa: F401  (its import builds the cache)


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
