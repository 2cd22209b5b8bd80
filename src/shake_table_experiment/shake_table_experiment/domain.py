"""One experiment per ROS domain on this machine: a lock that ``shake-table run`` holds for the whole run.

The run's nodes also refuse another experiment they discover on the domain (``table_plant.node``), but DDS
discovery on a busy machine took up to 2.5 s here, longer than a plant waits before it starts: a second run started
beside a running one then ran beside it, and the two runs' messages shared the topics' queues (the second run's bag
lost messages). The lock needs no discovery: a second ``run`` on the same ``ROS_DOMAIN_ID`` fails to take it at once
and refuses to start, naming the run that holds it. The lock is an ``flock`` on a file in the temporary directory,
released by the kernel when its holder ends, however it ends. It covers this machine - the whole domain here, where
DDS discovery stays on localhost (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``); beyond it, the plant's own check
remains.
"""

from __future__ import annotations

import fcntl
import json
import os
import tempfile
import time
from pathlib import Path

from shake_table_experiment.errors import DomainBusyError


def domain_id() -> int:
    """The ROS domain of this process's runs (``ROS_DOMAIN_ID``, 0 when unset)."""
    try:
        return int(os.environ.get('ROS_DOMAIN_ID', '0') or 0)
    except ValueError:
        return 0


class HeldLock:
    """An ``flock`` on a file in the temporary directory, held by one process (a context manager).

    The holder's ``info`` (a JSON object) is written into the file, for the message that another process gets when
    it cannot take the lock (:meth:`busy`). The kernel releases the lock when its holder ends, however it ends.

    Parameters
    ----------
    name : str
        The lock file's name in the temporary directory.
    info : dict
        Who holds it (written into the file).
    """

    def __init__(self, name: str, info: dict) -> None:
        self.path = Path(tempfile.gettempdir()) / name
        self.info = info
        self._fd: int | None = None

    def busy(self, holder: dict) -> Exception:
        """The exception to raise when ``holder`` (what the holder wrote) holds the lock."""
        raise NotImplementedError

    def __enter__(self):
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = self._holder(fd)
            os.close(fd)
            raise self.busy(holder) from None
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps(self.info).encode())
        self._fd = fd
        return self

    @staticmethod
    def _holder(fd: int) -> dict:
        try:
            return json.loads(os.pread(fd, 4096, 0).decode() or '{}')
        except (OSError, ValueError):
            return {}

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            os.close(self._fd)           # releases the lock
            self._fd = None


class DomainLock(HeldLock):
    """Hold the ROS domain for one run (a context manager).

    Parameters
    ----------
    run_id : str
        The run that takes the domain.
    out_dir : path
        Where it writes, for the message another run gets.
    domain : int, optional
        The ROS domain (default: this process's).
    """

    def __init__(self, run_id: str, out_dir: str | Path, domain: int | None = None) -> None:
        self.domain = domain_id() if domain is None else domain
        super().__init__(f'shake-table-ros-domain-{self.domain}.lock',
                         {'run_id': run_id, 'pid': os.getpid(), 'out': str(out_dir),
                          'started': time.strftime('%Y-%m-%d %H:%M:%S')})

    def busy(self, holder: dict) -> Exception:
        """DomainBusyError naming the run that holds the domain."""
        return DomainBusyError(
            f'the ROS domain (ROS_DOMAIN_ID={self.domain}) is held by experiment {holder.get("run_id", "?")} '
            f'(shake-table run, pid {holder.get("pid", "?")}, since {holder.get("started", "?")}, writing '
            f'{holder.get("out", "?")}): wait for it to end or give this run another ROS_DOMAIN_ID')
