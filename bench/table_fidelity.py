"""Benchmark (not a test): what each effect of a physical table model does to the paper's Table 2 (the ablation).

    scripts/bench bench/table_fidelity.py [--table-model FILE] [--amplitudes 0.5 0.8 1.0] [--jobs 2] [--out DIR]

The nine Table 2 cells (JMA Kobe NS 0-40 s at 50/80/100 %; linear IBC, nonlinear IBC, nonlinear NSBC) in NDE,
offline (``simulate``: the same experiment loop as the graph, which a lockstep run equals to 1e-9), on:

* ``equivalent``: the equivalent table of Eq. 16 without noise (the graph's default table, the ideal);
* ``none``: the model with every effect off (the inner-loop level, noiseless);
* each effect alone (``actuator``, ``friction``, ...), and ``all`` of them (the model as its file says);
* ``all - EFFECT``: every effect but one;
* with ``--probes``: the model with one part of the acceleration path pushed further (the accelerometer's
  sensitivity back to 1, mains hum, more converter latency, a lightly damped table mode at 40 Hz).

It prints S_f / S_t per cell beside the paper's, the largest distance to the paper over the cells, and writes
``DIR/fidelity.csv`` and ``DIR/nsbc_error_spectrum.png`` (the spectrum of NSBC's tracking error at 80 % for
``equivalent``, ``none``, each effect alone and ``all``). docs/fidelity.md quotes its output.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_MODEL = ROOT / 'examples' / 'tables' / 'paper_electrodynamic.yaml'
CELLS = (('linear', 'ibc'), ('nonlinear', 'ibc'), ('nonlinear', 'nsbc'))


def variants(model) -> dict[str, object]:
    """Name -> table model (None: the equivalent table) of the ablation."""
    from table_plant.physical import TableModel
    out: dict[str, object] = {'equivalent': None, 'none': model.only()}
    effects = [e for e in TableModel.EFFECTS if e not in TableModel.PATHS]   # the paths: bench/measurement_path.py
    for effect in effects:
        out[effect] = model.only(effect)
    out['all'] = model
    for effect in effects:
        out[f'all - {effect}'] = model.only(*(e for e in model.enabled_effects() if e != effect))
    return out


def probes(model) -> dict[str, object]:
    """Name -> table model: the model with one part of the acceleration path - what NSBC feeds back through
    ``G0a^-1`` and IBC never uses - pushed past its file's value (``--probes``)."""
    acc, conv, vib = model.accelerometer, model.converter, model.vibration
    out: dict[str, object] = {
        'sensitivity 1.00': replace(model, accelerometer=replace(acc, sensitivity=1.0)),
        'hum 0.1 m/s^2, 60 Hz': replace(model, accelerometer=replace(acc, hum_rms=0.1, hum_hz=60.0)),
        'converter latency 4 steps': replace(model, converter=replace(conv, enabled=True, latency_steps=4)),
    }
    for participation in (0.10, 0.15, 0.20):
        out[f'mode 40 Hz, zeta 0.01, part. {participation:.2f}'] = replace(
            model, vibration=replace(vib, enabled=True, frequency_hz=40.0, damping=0.01,
                                     participation=participation))
    return out


def one(job: tuple[str, object, float, str, str, str]) -> dict:
    """One cell on one variant, offline; the scores and, for NSBC at 80 %, the error's spectrum."""
    from shake_table_experiment.case import Case
    from shake_table_experiment.simulation import simulate
    name, model, amplitude, structure, controller, record = job
    case = Case(mode='nde', record=record, amplitude=amplitude, window=(0.0, 40.0), structure=structure,
                controller=controller, noise=None, table_model=model)
    t0 = time.perf_counter()
    r = simulate(case)
    row = {'variant': name, 'amplitude': amplitude, 'structure': structure, 'controller': controller,
           'S_f': r.scores.s_f, 'S_t': r.scores.s_t, 'status': r.status, 'wall_s': time.perf_counter() - t0}
    if controller == 'nsbc' and amplitude == 0.8:
        from scipy.signal import welch
        f, p = welch(r.acceleration - r.reference[:r.acceleration.size], fs=1000.0, nperseg=4096)
        row['spectrum'] = (f, p)
    return row


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--table-model', default=str(DEFAULT_MODEL), help='the model file (default the example)')
    p.add_argument('--amplitudes', type=float, nargs='+', default=[0.5, 0.8, 1.0])
    p.add_argument('--variants', nargs='+', help='only these variants (default all)')
    p.add_argument('--probes', action='store_true',
                   help='also the acceleration-path probes: the model with its sensitivity, hum, latency or a '
                        'table mode near NSBC\'s loop pushed further')
    p.add_argument('--jobs', type=int, default=2, help='worker processes (default 2)')
    p.add_argument('--out', default='runs/fidelity', help='output directory (default runs/fidelity)')
    args = p.parse_args()
    from shake_table_paper.results import TABLE2
    from shake_table_studies.campaign import kobe_record
    from table_plant.physical import read_table_model
    record = kobe_record(None)
    model = read_table_model(args.table_model)
    chosen = variants(model)
    spectrum_variants = [name for name in chosen if not name.startswith('all - ')]
    if args.probes:
        chosen.update(probes(model))
    if args.variants:
        chosen = {k: v for k, v in chosen.items() if k in args.variants}
    jobs = [(name, m, a, s, c, record) for name, m in chosen.items() for a in args.amplitudes for s, c in CELLS]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    rows = []
    with ProcessPoolExecutor(args.jobs) as pool:
        for k, row in enumerate(pool.map(one, jobs), 1):
            rows.append(row)
            print(f'[{k}/{len(jobs)}] {row["variant"]:24s} {row["amplitude"]:.0%} {row["structure"]:9s} '
                  f'{row["controller"]:4s} S_f {row["S_f"]:6.2f} S_t {row["S_t"]:6.2f} ({row["wall_s"]:.1f} s)',
                  file=sys.stderr, flush=True)
    with open(out / 'fidelity.csv', 'w', newline='') as f:
        w = csv.DictWriter(f, ['variant', 'amplitude', 'structure', 'controller', 'S_f', 'S_t', 'paper_S_f',
                               'paper_S_t', 'status'])
        w.writeheader()
        for r in rows:
            paper = TABLE2[(r['amplitude'], r['structure'], r['controller'])]
            w.writerow({k: r[k] for k in ('variant', 'amplitude', 'structure', 'controller', 'S_f', 'S_t',
                                          'status')} | {'paper_S_f': paper[0], 'paper_S_t': paper[1]})
    header = ' | '.join(f'{a:.0%} {s[:3]} {c.upper()}' for a in args.amplitudes for s, c in CELLS)
    print(f'\nS_f / S_t of the Table 2 cells, offline NDE ({time.monotonic() - t0:.0f} s); last column: the largest '
          f'|here - paper| over the cells, S_f / S_t\n')
    print(f'| variant | {header} | max distance |')
    print('|---|' + '---|' * (len(args.amplitudes) * len(CELLS) + 1))
    paper_row = ' | '.join(f'{TABLE2[(a, s, c)][0]:.2f} / {TABLE2[(a, s, c)][1]:.2f}' for a in args.amplitudes
                           for s, c in CELLS)
    print(f'| paper Table 2 | {paper_row} | |')
    for name in chosen:
        cells = {(r['amplitude'], r['structure'], r['controller']): r for r in rows if r['variant'] == name}
        text = ' | '.join(f'{cells[(a, s, c)]["S_f"]:.2f} / {cells[(a, s, c)]["S_t"]:.2f}' for a in args.amplitudes
                          for s, c in CELLS)
        df = max(abs(cells[k]['S_f'] - TABLE2[k][0]) for k in cells)
        dt = max(abs(cells[k]['S_t'] - TABLE2[k][1]) for k in cells)
        print(f'| {name} | {text} | {df:.2f} / {dt:.2f} |')
    spectra = {r['variant']: r['spectrum'] for r in rows if 'spectrum' in r}
    if spectra:
        import matplotlib
        matplotlib.use('Agg')
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for name, (f, pxx) in spectra.items():
            if name not in spectrum_variants:
                continue
            ax.semilogy(f, pxx, lw=1.6 if name in ('equivalent', 'all') else 0.9, label=name)
        ax.axvline(20.0, color='k', lw=0.6, ls=':')
        ax.set(xlim=(0, 200), xlabel='frequency [Hz]', ylabel='PSD of a_table - a_ref [(m/s2)^2/Hz]',
               title='NSBC, Kobe 80 %, NDE: tracking error by table effect (S_f counts 0-20 Hz)')
        ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        fig.savefig(out / 'nsbc_error_spectrum.png', dpi=120)
    print(f'\nwritten   {out}/fidelity.csv, {out}/nsbc_error_spectrum.png')
    return 0


if __name__ == '__main__':
    sys.exit(main())
