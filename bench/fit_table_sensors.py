"""Benchmark (not a test): fit the accelerometer of a table model to the IBC cells of Table 2 at 80 %, then predict.

    scripts/bench bench/fit_table_sensors.py [--table-model FILE] [--out FILE] [--jobs 2]

The fit sees two cells: linear and nonlinear IBC at 80 % Kobe (NDE, offline, the same loop as the graph), S_f /
S_t 99.67 / 99.11 and 79.78 / 71.18. IBC is a feed-forward: what it loses on the real table beyond the
disturbance is the measurement and the model gap. Two parameters of the accelerometer, the part S_t reads, are
fitted:

* ``sensitivity`` (a calibration error: a gain on the signal, which costs S_f and S_t alike at every amplitude);
* ``noise_rms`` (the noise floor: mostly above 20 Hz, so it costs S_t and hardly S_f, and more at small
  amplitudes).

The paper's linear IBC shows both signatures: S_f is flat over the amplitudes (99.68 / 99.67 / 99.63) and S_t
falls towards 50 % (99.18 / 99.11 / 98.77). Linear IBC alone cannot tell a sensitivity above 1 from one below
(both cost it about alike); nonlinear IBC can: the NDE's structure is driven by the table's displacement and the
velocity Eq. 6 fuses from the measured displacement and acceleration (not by the acceleration itself:
``SDOFStructure.step`` leaves it unused, as Eq. 5-6 do), so the sensitivity changes the velocity its damping and
hold integrator see, and with it the disturbance it feeds back. NSBC's 80 % cell is left out of the fit: no parameter of the
model in its range moves it (docs/fidelity.md), and with it the fit would only trade the IBC cells for nothing.
Every other value stays as the model file has it. The fit is least squares on the four scores
(scipy.optimize.least_squares, bounded to each field's range); the fitted model is then run on the nine Table 2
cells, the seven the fit never saw being the prediction. It prints each evaluation, the fit, and the nine cells
beside the paper's, and writes the fitted model file (``--out``).
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))
from table_fidelity import CELLS, DEFAULT_MODEL, one  # noqa: E402

FIT_CELLS = ((0.8, 'linear', 'ibc'), (0.8, 'nonlinear', 'ibc'))


def with_accelerometer(model, sensitivity: float, noise_rms: float):
    """``model`` with the accelerometer's sensitivity and noise floor set."""
    return replace(model, accelerometer=replace(model.accelerometer, sensitivity=float(sensitivity),
                                                noise_rms=float(noise_rms)))


def _table3_cell(job) -> tuple[float, float]:
    from shake_table_experiment.simulation import simulate
    r = simulate(job)
    return r.scores.s_f, r.scores.s_t


def predict_table3(model, record: str, jobs: int) -> list:
    """The cells of the paper's Table 3 (``campaign --matrix table3``) on ``model``: ((cell, paper), scores)."""
    from shake_table_paper.results import TABLE3
    from shake_table_studies.campaign import paper_matrix
    cases = [replace(c.case, table_model=model, noise=None) for c in paper_matrix('table3', record)]
    with ProcessPoolExecutor(jobs) as pool:
        got = list(pool.map(_table3_cell, cases))
    return list(zip(TABLE3.items(), got))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--table-model', default=str(DEFAULT_MODEL), help='the model to start from (default the example)')
    p.add_argument('--out', help='write the fitted model file here (default: print only)')
    p.add_argument('--jobs', type=int, default=2, help='worker processes for the nine cells (default 2)')
    args = p.parse_args()
    from shake_table_paper.results import TABLE2
    from shake_table_studies.campaign import kobe_record
    from shake_table_graph.schema import PARAM
    from table_plant.physical import Accelerometer, read_table_model, write_table_model
    record = kobe_record(None)
    model = read_table_model(args.table_model)
    if not model.accelerometer.enabled:
        print(f'{args.table_model}: the accelerometer is switched off: nothing to fit', file=sys.stderr)
        return 2
    info = {f.name: f.metadata[PARAM] for f in fields(Accelerometer) if PARAM in f.metadata}
    target = np.array([score for cell in FIT_CELLS for score in TABLE2[cell]])
    t0 = time.monotonic()
    evaluations = []
    pool = ProcessPoolExecutor(args.jobs)

    def scores(x: np.ndarray) -> np.ndarray:
        trial = with_accelerometer(model, *x)
        rows = list(pool.map(one, [('fit', trial, *cell, record) for cell in FIT_CELLS]))
        got = np.array([score for row in rows for score in (row['S_f'], row['S_t'])])
        evaluations.append((x.copy(), got))
        text = ', '.join(f'{got[2 * i]:.2f} / {got[2 * i + 1]:.2f}' for i in range(len(FIT_CELLS)))
        print(f'[{len(evaluations)}] sensitivity {x[0]:.4f} noise_rms {x[1]:.4f} m/s^2 -> S_f / S_t {text} '
              f'({time.monotonic() - t0:.0f} s)', file=sys.stderr, flush=True)
        return got - target

    x0 = np.array([model.accelerometer.sensitivity, model.accelerometer.noise_rms])
    lower = [info['sensitivity'].low, info['noise_rms'].low]
    upper = [info['sensitivity'].high, 0.5]          # 0.5 m/s^2 rms is far past any servo accelerometer's floor
    fit = least_squares(scores, x0, bounds=(lower, upper), diff_step=[1e-3, 2e-2], x_scale=[0.01, 0.01],
                        xtol=1e-4, ftol=1e-4)
    sensitivity, noise = fit.x
    fitted = with_accelerometer(model, sensitivity, noise)
    fitted = replace(fitted, name=f'{model.name}; accelerometer fitted to Table 2, IBC at 80 %')
    print(f'\nfit ({len(evaluations)} runs, {time.monotonic() - t0:.0f} s): sensitivity {sensitivity:.4f}, '
          f'noise_rms {noise:.4f} m/s^2; residuals (S_f, S_t of each fitted cell) '
          f'{", ".join(f"{r:+.2f}" for r in fit.fun)} points')
    jobs = [('fitted', fitted, a, s, c, record) for a in (0.5, 0.8, 1.0) for s, c in CELLS]
    with pool:
        rows = list(pool.map(one, jobs))
    print('\n| cell | paper S_f / S_t | fitted model S_f / S_t | distance S_f / S_t | |')
    print('|---|---|---|---|---|')
    for r in rows:
        key = (r['amplitude'], r['structure'], r['controller'])
        paper = TABLE2[key]
        role = 'fitted to' if key in FIT_CELLS else 'predicted'
        print(f'| {r["amplitude"]:.0%} {r["structure"]} {r["controller"].upper()} | {paper[0]:.2f} / {paper[1]:.2f} | '
              f'{r["S_f"]:.2f} / {r["S_t"]:.2f} | {r["S_f"] - paper[0]:+.2f} / {r["S_t"] - paper[1]:+.2f} | {role} |')
    table3 = predict_table3(fitted, record, args.jobs)
    print('\nTable 3 (the table carrying the steel structure, mounted, the controller on Eq. 17; never seen by the '
          'fit):\n')
    print('| cell | paper S_f / S_t | fitted model S_f / S_t | distance S_f / S_t |')
    print('|---|---|---|---|')
    for (key, paper), (s_f, s_t) in table3:
        print(f'| {key[0]:.0%} {key[2].upper()} | {paper[0]:.2f} / {paper[1]:.2f} | {s_f:.2f} / {s_t:.2f} | '
              f'{s_f - paper[0]:+.2f} / {s_t - paper[1]:+.2f} |')
    if args.out:
        write_table_model(fitted, args.out)
        print(f'\nwritten   {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
