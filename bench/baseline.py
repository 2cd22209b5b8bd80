"""A second checkout for the benchmarks' ``--baseline REV``: built in a temporary directory, measured in turn.

``Side`` is one checkout with the environment its own ``scripts/env.sh`` gives (its colcon install space first on
every path, the project's ``.venv`` shared: the baseline's ``.venv`` is a link to this checkout's, so its
bootstrap installs nothing new when its pins are a subset, as they are for every earlier revision). A benchmark
runs its measurement as a child process in each side's environment, alternating sides, so both see the same
machine within one run.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Side:
    """One checkout to measure: its name, root and environment."""

    name: str
    root: Path
    env: dict[str, str]

    def run(self, argv: list[str], timeout: float, **kwargs) -> subprocess.CompletedProcess:
        """Run ``argv`` in this side's environment (bounded by ``timeout`` seconds)."""
        return subprocess.run(argv, env=self.env, cwd=self.root, timeout=timeout, **kwargs)


def _environment(root: Path) -> dict[str, str]:
    """The environment ``root/scripts/env.sh`` sets up, from a clean one (nothing of this process's paths)."""
    keep = {k: os.environ[k] for k in ('HOME', 'LANG', 'TERM', 'TMPDIR', 'ROS_DOMAIN_ID') if k in os.environ}
    keep['PATH'] = '/usr/local/bin:/usr/bin:/bin'
    out = subprocess.run(['bash', '-c', f'source "{root}/scripts/env.sh" >&2 && env -0'], env=keep,
                         capture_output=True, timeout=1800)
    if out.returncode != 0:
        sys.stderr.write(out.stderr.decode(errors='replace')[-3000:])
        raise SystemExit(f'{root}: scripts/env.sh failed (exit {out.returncode})')
    return dict(item.split('=', 1) for item in out.stdout.decode().split('\0') if '=' in item)


def current() -> Side:
    """This checkout."""
    return Side('current', ROOT, _environment(ROOT))


def baseline(rev: str, keep: bool = False) -> Side:
    """The checkout of ``rev``, exported into a temporary directory and bootstrapped there."""
    sha = subprocess.run(['git', '-C', str(ROOT), 'rev-parse', '--verify', f'{rev}^{{commit}}'], check=True,
                         capture_output=True, text=True, timeout=30).stdout.strip()
    tmp = Path(tempfile.mkdtemp(prefix=f'shake-table-baseline-{sha[:8]}-'))
    tree = tmp / 'tree'
    tree.mkdir()
    archive = subprocess.Popen(['git', '-C', str(ROOT), 'archive', sha], stdout=subprocess.PIPE)
    subprocess.run(['tar', '-x', '-C', str(tree)], stdin=archive.stdout, check=True, timeout=120)
    archive.wait(timeout=60)
    (tree / '.venv').symlink_to(ROOT / '.venv')
    shared = ROOT.parent / 'shared'
    if shared.exists():                         # the records, where the checkout looks for them
        (tmp / 'shared').symlink_to(shared)
    print(f'baseline {rev} ({sha[:10]}): building in {tree} ...', file=sys.stderr, flush=True)
    side = Side(f'baseline {rev}', tree, _environment(tree))
    if not keep:
        import atexit
        import shutil
        atexit.register(shutil.rmtree, tmp, True)
    return side


def median(values: list[float]) -> float:
    """The median (of the finite values; NaN when there is none)."""
    import statistics
    finite = [v for v in values if v is not None and v == v]
    return statistics.median(finite) if finite else float('nan')
