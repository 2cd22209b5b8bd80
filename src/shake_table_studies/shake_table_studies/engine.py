"""The campaign engine: every case a task on ``dask.distributed``, from one laptop to a cluster.

By default :func:`open_client` starts a ``LocalCluster`` of worker *processes* on this machine, one thread each (an
OpenSeesPy structure holds one live model per process; the DDS participants of a graph case want a process of
their own too). With ``scheduler`` / ``scheduler_file`` it joins a cluster started with ``dask scheduler`` and
``dask worker`` instead (docs/studies.md).

What the engine promises, and how:

- **No case is lost to a worker that dies.** The scheduler reschedules the tasks of a lost worker on the others
  (Dask's ``allowed-failures``, 3 by default); a case whose workers keep dying comes back as ``KilledWorker`` and is
  recorded as failed with that error. A case that raises is recorded as failed with its error, and the study goes
  on (:func:`run_cases` never lets one case end the others).
- **Graph cases run only where a graph can run**: they ask for the worker resource :data:`GRAPH_RESOURCE`
  (``dask worker --resources ros_graph=1``; the local cluster's workers all have it) and each worker process gets a
  ROS domain of its own on its machine (:class:`RosDomainPlugin`), so two graph cases never share topics.
  Wall-clock cases also need the machine's cores to hold their 1 kHz tick: at most ``wall_jobs`` of them are in
  flight at once (default 1).
- **Every wait is bounded**: connecting to a scheduler gives up after :data:`CONNECT_TIMEOUT_S`; a cluster left
  without a single worker for :data:`NO_WORKER_TIMEOUT_S` ends the study with an error (the results so far are kept,
  and the same command resumes).
"""

from __future__ import annotations

import fcntl
import os
import tempfile
import time
import traceback
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from distributed import WorkerPlugin

from shake_table_experiment.errors import CaseError

if TYPE_CHECKING:
    from distributed import Client

#: The worker resource a graph case (runner ``lockstep`` or ``wall``) asks for: one graph at a time per worker.
GRAPH_RESOURCE = 'ros_graph'
CONNECT_TIMEOUT_S = 30.0
NO_WORKER_TIMEOUT_S = 60.0
POLL_S = 1.0
#: The ROS domains the workers of one machine take, one each (Linux allows 0-232 with the default ports).
DOMAIN_RANGE = (1, 232)


class EngineCase(Protocol):
    """What the engine reads of a case (``campaign.CampaignCase``): its id and where it runs."""

    case_id: str
    runner: str            # 'simulate', 'lockstep' or 'wall'


class RosDomainPlugin(WorkerPlugin):
    """A worker plugin that gives its worker process a ROS domain no other worker on the machine holds.

    Each worker takes the first free domain from ``first`` on by an ``flock`` on a file in the temporary directory
    (released by the kernel when the worker ends, however it ends) and sets ``ROS_DOMAIN_ID``; the graph cases it
    runs start their nodes on it. The lock files are the workers' own; a graph run on the domain still takes the
    run's domain lock (:class:`~shake_table_experiment.domain.DomainLock`), so a run started by hand on the same
    domain is refused, not mixed in.
    """

    name = 'shake-table-ros-domain'

    def __init__(self, first: int = DOMAIN_RANGE[0]) -> None:
        self.first = first
        self._fd: int | None = None

    def setup(self, worker=None) -> None:
        """Take a domain (called by the worker at its start and when the plugin is registered)."""
        if self._fd is not None:
            return
        for domain in range(max(self.first, DOMAIN_RANGE[0]), DOMAIN_RANGE[1] + 1):
            fd = os.open(Path(tempfile.gettempdir()) / f'shake-table-worker-domain-{domain}.lock',
                         os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue
            self._fd = fd
            os.environ['ROS_DOMAIN_ID'] = str(domain)
            return
        raise RuntimeError(f'no free ROS domain in {self.first}-{DOMAIN_RANGE[1]} for this worker')

    def teardown(self, worker=None) -> None:
        """Release the domain."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


@contextmanager
def open_client(jobs: int, scheduler: str | None = None, scheduler_file: str | None = None) -> Iterator[Client]:
    """A ``distributed.Client``: of a ``LocalCluster`` of ``jobs`` worker processes, or of a running scheduler.

    Parameters
    ----------
    jobs : int
        Worker processes of the local cluster (one thread each), >= 1; ignored with a scheduler.
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``).
    scheduler_file : str, optional
        The scheduler's ``--scheduler-file`` (on a file system the client shares with it).
    """
    import logging

    from distributed import Client, LocalCluster
    if scheduler and scheduler_file:
        raise CaseError('give --scheduler or --scheduler-file, not both')
    if scheduler or scheduler_file:
        try:
            client = Client(scheduler, scheduler_file=scheduler_file, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as err:
            where = scheduler or f'the scheduler of {scheduler_file}'
            raise CaseError(f'cannot reach {where} within {CONNECT_TIMEOUT_S:g} s: {err} (is "dask scheduler" '
                            'running, and the address or file right?)') from err
        try:
            check_workers(client)
            yield client
        finally:
            client.close()
        return
    if jobs < 1:
        raise CaseError(f'--jobs must be >= 1, got {jobs}')
    cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=':0',
                           resources={GRAPH_RESOURCE: 1}, silence_logs=logging.ERROR)
    try:
        client = Client(cluster, timeout=CONNECT_TIMEOUT_S)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def check_workers(client: Client) -> None:
    """CaseError naming the workers of a running cluster that cannot import the project, and how to start them:
    without it every case fails on them with the same ModuleNotFoundError (a worker started without
    ``scripts/env.sh``)."""
    import cloudpickle

    from shake_table_studies import worker_check
    # by value: the check must reach a worker that cannot import this package
    cloudpickle.register_pickle_by_value(worker_check)
    try:
        answers = client.run(worker_check.project_importable)
    except Exception:  # noqa: BLE001 - a worker that cannot even run this fails its cases with its own reason
        return
    finally:
        cloudpickle.unregister_pickle_by_value(worker_check)
    bad = {worker: why for worker, why in answers.items() if why}
    if bad:
        worker, why = next(iter(bad.items()))
        raise CaseError(f'{len(bad)} of {len(answers)} Dask worker(s) cannot import the project ({worker}: {why}); '
                        'start each worker in the project\'s environment: source scripts/env.sh && dask worker '
                        'ADDRESS --resources ros_graph=1 (docs/studies.md)')


def graph_capable_workers(client: Client) -> int:
    """Workers of the cluster that offer :data:`GRAPH_RESOURCE`."""
    workers = client.scheduler_info(n_workers=-1).get('workers', {})
    return sum(1 for w in workers.values() if w.get('resources', {}).get(GRAPH_RESOURCE, 0) >= 1)


def failed_result(error: BaseException | str) -> dict:
    """The result of a case that did not run to an end: status ``failed`` and its error."""
    text = error if isinstance(error, str) else f'{type(error).__name__}: {error}'
    return {'status': 'failed', 'error': text, 'S_f': None, 'S_t': None, 'steps': 0}


def run_task(run: Callable[[EngineCase, Path], dict], item: EngineCase, out_dir: str) -> dict:
    """``run(item, out_dir)`` on a worker; a case that raises comes back as a failed result, with the traceback's
    end."""
    try:
        return run(item, Path(out_dir))
    except Exception as err:  # noqa: BLE001 - any error of one case is that case's result, never the study's end
        result = failed_result(err)
        result['traceback'] = ''.join(traceback.format_exception(err)[-3:])
        return result


def run_cases(client: Client, items: list[EngineCase], out_dir: Path, on_result: Callable[[EngineCase, dict], None],
              wall_jobs: int = 1, *, run: Callable[[EngineCase, Path], dict]) -> None:
    """Run ``run(item, out_dir)`` for each of ``items`` on the cluster of ``client`` (``run`` importable on the
    workers: ``campaign.run_one``); call ``on_result(item, result)`` as each one ends.

    Offline cases are submitted at once; graph cases ask for :data:`GRAPH_RESOURCE`; wall-clock cases are kept to
    ``wall_jobs`` in flight. A case whose workers died more often than the scheduler allows is reported failed.
    """
    from distributed import wait

    if wall_jobs < 1:
        raise CaseError(f'--wall-jobs must be >= 1, got {wall_jobs}')
    graph = [i for i in items if i.runner != 'simulate']
    if graph and graph_capable_workers(client) == 0:
        _wait_for_workers(client, lambda: graph_capable_workers(client) > 0,
                          f'no worker of the cluster offers the {GRAPH_RESOURCE} resource, which the {len(graph)} '
                          f'graph case(s) need: start workers with "dask worker ADDRESS --resources '
                          f'{GRAPH_RESOURCE}=1"')
    client.register_plugin(RosDomainPlugin(_first_domain()), name=RosDomainPlugin.name)
    walls = [i for i in items if i.runner == 'wall']
    pending: dict = {}

    def submit(item: EngineCase) -> None:
        resources = {GRAPH_RESOURCE: 1} if item.runner != 'simulate' else None
        fut = client.submit(run_task, run, item, str(out_dir), key=f'case-{item.case_id}-{uuid.uuid4().hex[:8]}',
                            pure=False, resources=resources)
        pending[fut] = item

    for item in items:
        if item.runner != 'wall':
            submit(item)
    queued = list(walls)
    while queued and sum(1 for i in pending.values() if i.runner == 'wall') < wall_jobs:
        submit(queued.pop(0))
    no_worker_since: float | None = None
    while pending:
        try:
            done, _ = wait(list(pending), timeout=POLL_S, return_when='FIRST_COMPLETED')
        except TimeoutError:                 # nothing ended within the poll: look at the workers
            done = set()
        for fut in done:
            item = pending.pop(fut)
            try:
                result = fut.result()
            except Exception as err:  # noqa: BLE001 - KilledWorker, CancelledError, a lost scheduler: the case's end
                result = failed_result(err)
            on_result(item, result)
            if item.runner == 'wall' and queued:
                submit(queued.pop(0))
        if not done:
            if client.scheduler_info(n_workers=-1).get('workers'):
                no_worker_since = None
            elif no_worker_since is None:
                no_worker_since = time.monotonic()
            elif time.monotonic() - no_worker_since > NO_WORKER_TIMEOUT_S:
                for fut in pending:
                    fut.cancel()
                raise CaseError(f'the cluster has had no worker for {NO_WORKER_TIMEOUT_S:g} s with '
                                f'{len(pending) + len(queued)} case(s) left: the finished cases are kept, run the '
                                'same command again to resume')


def _wait_for_workers(client: Client, ready: Callable[[], bool], message: str) -> None:
    deadline = time.monotonic() + NO_WORKER_TIMEOUT_S
    while not ready():
        if time.monotonic() > deadline:
            raise CaseError(f'{message} (waited {NO_WORKER_TIMEOUT_S:g} s)')
        time.sleep(POLL_S)


def _first_domain() -> int:
    from shake_table_experiment.domain import domain_id
    return domain_id() + 1
