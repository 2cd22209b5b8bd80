"""Output directories of the ``shake-table`` commands: checked before anything is written.

A command checks its ``--out`` (or a run's default directory) before it starts: a path that is a file, that lies
under a file, or under which nothing can be written, is one line and exit status 2, and nothing is written. The
check writes nothing either: it creates and removes a temporary directory where the output would go.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from shake_table_bringup.errors import CaseError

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


def check_new_run_dir(path: str | Path) -> Path:
    """``check_output_dir`` for an explicit ``run --out``: a directory that holds a run already is refused."""
    p = check_output_dir(path)
    for name in ('bag', 'summary.json'):
        if (p / name).exists():
            raise CaseError(f'{p / name} exists already: {p} holds a run; choose another --out or remove it')
    return p


def next_run_dir(root: Path = RUNS_DIR) -> Path:
    """A new directory name for a run without ``--out``: ``runs/<date>-<time>`` (``-2``, ``-3`` when taken)."""
    stamp = time.strftime('%Y%m%d-%H%M%S')
    candidate = root / stamp
    n = 2
    while candidate.exists():
        candidate = root / f'{stamp}-{n}'
        n += 1
    return check_output_dir(candidate)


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
