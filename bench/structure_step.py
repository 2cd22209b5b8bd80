"""Benchmark (not a test): the cost of one 1 ms step of each kind of numerical structure.

    scripts/bench bench/structure_step.py [--seconds S] [--repeat N]

Drives every structure with the same table motion, that of an offline NDE run of JMA Kobe NS at 80 % (the
built-in synthetic motion without ../shared), displacement, Eq. 6 velocity and acceleration per step, and prints
p50 / p99 / max of the time per ``step()`` call: the paper's SDOF (built in), shear3.yaml (built-in shear
building), shear3_opensees.py and frame2d_opensees.py (36 DOF) in OpenSeesPy. Each structure runs in its own
process (OpenSees keeps one model per process), one after the other, and the machine's Python speed
(``platform_probe.speed``) is printed before and after: on these shared machines it varies.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from platform_probe import speed
from shake_table_studies.campaign import kobe_ns_path
from shake_table_experiment.case import Case
from shake_table_experiment.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / 'examples' / 'structures'
STRUCTURES = {'paper SDOF (built in, Eq. 11)': EXAMPLES / 'paper_nonlinear.yaml',
              'shear3.yaml (built in, 3 storeys)': EXAMPLES / 'shear3.yaml',
              'shear3_opensees.py (OpenSeesPy)': EXAMPLES / 'shear3_opensees.py',
              'frame2d_opensees.py (OpenSeesPy, 36 DOF)': EXAMPLES / 'frame2d_opensees.py'}

_CHILD = '''
import json, sys, time
import numpy as np
from numerical_structure.model_file import read_structure_model
from numerical_structure.velocity import VelocityFusion
from shake_table_paper.values import VELOCITY_SWITCHING_HZ
motion = np.load(sys.argv[2])
structure = read_structure_model(sys.argv[1]).build(0.001)
fusion = VelocityFusion(0.001, VELOCITY_SWITCHING_HZ)
clock = time.perf_counter_ns
times = []
for d, a in motion:
    v = fusion.update(d, a)
    t0 = clock()
    structure.step(d, v, a)
    times.append(clock() - t0)
structure.close()
print(json.dumps(times))
'''


def table_motion(seconds: float) -> np.ndarray:
    """(steps, 2): measured displacement and acceleration of the table in an offline NDE run at 80 %."""
    kobe = kobe_ns_path()
    case = Case(record=str(kobe) if kobe.is_file() else None, amplitude=0.8, window=(0.0, seconds), mode='nde')
    r = simulate(case)
    return np.column_stack([r.displacement, r.acceleration])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='seconds of motion per run (default 20)')
    parser.add_argument('--repeat', type=int, default=3, help='runs per structure; medians printed (default 3)')
    args = parser.parse_args()
    import tempfile
    print(f"python speed before: {speed()['loop_ns_per_iteration']:.1f} ns/iteration")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'motion.npy'
        np.save(path, table_motion(args.seconds))
        print(f'{"structure":44s} {"p50 us":>8s} {"p99 us":>8s} {"max us":>8s}   ({args.repeat} runs of '
              f'{args.seconds:g} s, medians)')
        results = {}
        for name, model in STRUCTURES.items():
            runs = []
            for _ in range(args.repeat):
                out = subprocess.run([sys.executable, '-c', _CHILD, str(model), str(path)], capture_output=True,
                                     text=True, check=True)
                t = np.array(json.loads(out.stdout.strip().splitlines()[-1])) / 1e3
                runs.append((np.percentile(t, 50), np.percentile(t, 99), t.max()))
            p50, p99, mx = (statistics.median(r[i] for r in runs) for i in range(3))
            results[name] = {'p50_us': p50, 'p99_us': p99, 'max_us': mx}
            print(f'{name:44s} {p50:8.1f} {p99:8.1f} {mx:8.0f}')
    print(f"python speed after:  {speed()['loop_ns_per_iteration']:.1f} ns/iteration")
    print(json.dumps({'date': time.strftime('%Y-%m-%d'), 'results': results}))


if __name__ == '__main__':
    main()
