"""Output directories of the ``shake-table`` commands: checked before anything is written.

A command checks its ``--out`` (or a run's default directory) before it starts: a path that is a file, that lies
under a file, or under which nothing can be written, is one line and exit status 2, and nothing is written. The
check writes nothing either: it creates and removes a temporary directory where the output would go.

A run's or a campaign's directory is held by the command that writes it (:class:`OutputLock`, an ``flock``
beside the domain's): a second command that would write into it is refused at once, naming the holder. The
directory says what it holds (``.shake-table.json``: ``run`` or ``campaign``), so that ``run --out`` into a
campaign's directory and ``campaign --out`` into a run's are refused; directories of earlier versions are known
by what they hold (``bag/``, ``params.yaml``: a run; ``cases/``: a campaign).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

from shake_table_experiment.domain import HeldLock
from shake_table_experiment.errors import CaseError, PreflightError

#: Where ``shake-table run`` puts a run without ``--out``, and the link to the newest one.
RUNS_DIR, LATEST = Path('runs'), 'latest'


def check_output_dir(path: str | Path, option: str = '--out') -> Path:
    """Return ``path`` if a command can write its output there; raise CaseError naming why not.

    Parameters
    ----------
    path : path
        The output directory; it may exist (as a directory) or not.
    option : str
        The option it came from, for the message.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise CaseError(f'{option} {path}: is a file, not a directory')
    ancestor = p
    while not ancestor.exists():
        if ancestor == ancestor.parent:
            break
        ancestor = ancestor.parent
    if ancestor.exists() and not ancestor.is_dir():
        raise CaseError(f'{option} {path}: {ancestor} is a file, not a directory')
    try:
        os.rmdir(tempfile.mkdtemp(prefix='.shake-table-check-', dir=ancestor))
    except OSError as err:
        raise CaseError(f'{option} {path}: nothing can be written under {ancestor} ({err.strerror})') from err
    return p


#: The file in which an output directory says what it holds.
MARKER = '.shake-table.json'
#: What an output directory of an earlier version holds, by kind.
_KIND_SIGNS = {'run': ('bag', 'params.yaml', 'plant_end.json'), 'campaign': ('cases',), 'tune': ('study.db',)}


def directory_kind(path: str | Path) -> str | None:
    """What the directory ``path`` holds: ``run``, ``campaign``, ``tune`` or None (absent, empty or anything
    else)."""
    p = Path(path)
    try:
        kind = json.loads((p / MARKER).read_text()).get('kind')
    except (OSError, ValueError, AttributeError):
        kind = None
    if kind in _KIND_SIGNS:
        return kind
    for kind, signs in _KIND_SIGNS.items():
        if any((p / sign).exists() for sign in signs):
            return kind
    return None


def mark_directory(path: Path, kind: str, identity: str) -> None:
    """Write the marker that says ``path`` holds a ``kind`` (``run``, ``campaign`` or ``tune``) named
    ``identity``."""
    (path / MARKER).write_text(json.dumps({'kind': kind, 'id': identity,
                                           'created': time.strftime('%Y-%m-%d %H:%M:%S')}) + '\n')


def refuse_other_kind(path: str | Path, kind: str, option: str = '--out') -> None:
    """CaseError when ``path`` holds a directory of the other kind (a run's for a campaign, a campaign's for a run)."""
    held = directory_kind(path)
    if held is not None and held != kind:
        what = {'run': 'a run (shake-table run: bag/, summary.json)',
                'campaign': 'a campaign (shake-table campaign: cases/, table.csv)',
                'tune': 'a tuning study (shake-table tune: study.db, tuning.md)'}[held]
        raise CaseError(f'{option} {path}: the directory holds {what}; a {kind} needs a directory of its own: '
                        f'choose another {option}')


class OutputLock(HeldLock):
    """Hold an output directory for one command (a context manager): a second command that would write there is
    refused at once (CaseError naming the holder). The lock is keyed on the directory's absolute path, so it needs
    no directory: a command that fails before it writes leaves nothing behind.

    Parameters
    ----------
    path : path
        The output directory (it need not exist).
    kind : str
        ``run`` or ``campaign``, for the message.
    identity : str
        The run id or the campaign's matrix, for the message.
    """

    def __init__(self, path: str | Path, kind: str, identity: str) -> None:
        self.out = Path(path)
        key = hashlib.sha1(str(self.out.resolve()).encode()).hexdigest()[:16]
        super().__init__(f'shake-table-out-{key}.lock', {'kind': kind, 'id': identity, 'pid': os.getpid(),
                                                          'out': str(self.out.resolve()),
                                                          'started': time.strftime('%Y-%m-%d %H:%M:%S')})

    def busy(self, holder: dict) -> Exception:
        """CaseError naming the command that holds the directory."""
        return CaseError(f'--out {self.out}: the directory is being written by another {holder.get("kind", "command")} '
                         f'({holder.get("id", "?")}, pid {holder.get("pid", "?")}, since '
                         f'{holder.get("started", "?")}): choose another --out or wait for it to end')


def check_free_space(path: str | Path, needed: int, what: str) -> None:
    """PreflightError (nothing is run) when the file system of ``path`` has less than ``needed`` bytes free.

    Parameters
    ----------
    path : path
        Where the output goes (it need not exist: its nearest existing ancestor's file system is asked).
    needed : int
        The bytes the output will take [bytes].
    what : str
        What needs them, for the message (``the run's bag of 40000 steps``).
    """
    ancestor = Path(path).resolve()
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    free = shutil.disk_usage(ancestor).free
    if free < needed:
        raise PreflightError(f'{what} needs about {needed / 1e6:.1f} MB, and {ancestor} has {free / 1e6:.1f} MB '
                             f'free: free {(needed - free) / 1e6:.1f} MB or more, or choose another --out')


def check_new_run_dir(path: str | Path) -> Path:
    """``check_output_dir`` for an explicit ``run --out``: a directory that holds a run or a campaign already is
    refused."""
    p = check_output_dir(path)
    refuse_other_kind(p, 'run')
    for name in ('bag', 'summary.json', 'params.yaml'):
        if (p / name).exists():
            raise CaseError(f'{p / name} exists already: {p} holds a run; choose another --out or remove it')
    return p


def next_run_dir(run_id: str, root: Path = RUNS_DIR) -> Path:
    """The new directory ``runs/<run id>`` of a run without ``--out``, made here (``mkdir`` is atomic: two runs
    started in the same second never share one; the run id's random suffix keeps their names apart)."""
    check_output_dir(root / run_id)
    root.mkdir(parents=True, exist_ok=True)
    candidate, n = root / run_id, 2
    while True:
        try:
            candidate.mkdir()
        except FileExistsError:
            candidate, n = root / f'{run_id}-{n}', n + 1
            continue
        return candidate


def point_latest(run_dir: Path, root: Path = RUNS_DIR) -> str | None:
    """Make ``runs/latest`` a link to ``run_dir``; return a warning when it cannot (an older real directory)."""
    latest = root / LATEST
    if latest.exists() and not latest.is_symlink():
        return f'{latest} is a directory (written by an older version): left as it is; this run is in {run_dir}'
    tmp = root / f'.{LATEST}-{os.getpid()}'
    if tmp.is_symlink() or tmp.exists():
        tmp.unlink()
    tmp.symlink_to(run_dir.name if run_dir.parent == root else run_dir.resolve())
    os.replace(tmp, latest)
    return None
