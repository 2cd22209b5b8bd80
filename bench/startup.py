"""Start-up time of the command line: ``shake-table --help`` and every subcommand's ``--help``, as a whole process.

    scripts/bench bench/startup.py [--repeat N]

Prints the median and the spread of N runs of each (wall time, through ``scripts/shake-table``, so the
environment script is included); issue 15's target is 0.3 s.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = ([], ['run'], ['simulate'], ['analyze'], ['sysid'], ['campaign'], ['report'], ['recover'],
            ['target'])


def main() -> int:
    """Measure and print the table."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--repeat', type=int, default=7, help='runs of each command (default 7)')
    args = parser.parse_args()
    print('| command | median [s] | min [s] | max [s] |\n|---|---|---|---|')
    for words in COMMANDS:
        times = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            subprocess.run([str(ROOT / 'scripts' / 'shake-table'), *words, '--help'], check=True,
                           stdout=subprocess.DEVNULL)
            times.append(time.perf_counter() - t)
        name = ' '.join(['shake-table', *words, '--help'])
        print(f'| `{name}` | {statistics.median(times):.3f} | {min(times):.3f} | {max(times):.3f} |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
