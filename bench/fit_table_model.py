"""Benchmark (not a test): fit a table model's inner loop to the paper's identification (Eq. 16, with its delay).

    scripts/bench bench/fit_table_model.py [--table-model FILE] [--out FILE]

The physical table's displacement loop is the paper's PID on the 50 Hz-filtered error acting on the moving mass
through its suspension and the actuator's gain ``ga``. Its frequency response from what enters the loop to the
measured displacement, with the table's pure delay and the converter's latency, is

    G(jw) = T(jw) exp(-jw (delay + latency dt)),   T = C L P / (1 + C L P),   P = ga / (m s^2 + ca s + ka)

and the paper identified ``1567 / (s^2 + 98.96 s + 1567)`` with 4 ms (Eq. 16) at 15 mm and a similar one at 5 mm.
This fits ``ga, ca, ka`` (the mass is the paper's 200 kg) and the delay (a whole number of steps) to Eq. 16's
complex response over 0.1-50 Hz, the identification's band, by least squares on the relative error - magnitude and
phase, where the inner-loop level's fit (``table_plant.models.INNER_LOOP_ACTUATOR``) took the magnitude. It prints
the fit and its error against the inner-loop level's, and writes the model file with the fitted values (the
amplifier's gain ``ga / Kf``: the ideal force source with the actuator off; with it on, its current loop's static
gain ``K / (K + R)`` and the back-EMF are the actuator's own effects).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parents[1]
DT = 1e-3


def loop_response(w: np.ndarray, m: float, ga: float, ca: float, ka: float) -> np.ndarray:
    """The inner loop's closed response T(jw) from its reference to the table's displacement."""
    from shake_table_paper.values import INNER_ERROR_FILTER_HZ, INNER_PID_DEN, INNER_PID_NUM
    s = 1j * w
    wf = 2 * np.pi * INNER_ERROR_FILTER_HZ
    c = np.polyval(INNER_PID_NUM, s) / np.polyval(INNER_PID_DEN, s) * wf / (s + wf)
    p = ga / (m * s * s + ca * s + ka)
    return c * p / (1 + c * p)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--table-model', default=str(ROOT / 'examples' / 'tables' / 'paper_electrodynamic.yaml'))
    p.add_argument('--out', help='write the fitted model file here (default: print only)')
    args = p.parse_args()
    from shake_table_paper.values import TABLE_C0, TABLE_DELAY, TABLE_K0, TABLE_M0
    from table_plant.models import INNER_LOOP_ACTUATOR
    from table_plant.physical import read_table_model, write_table_model
    model = read_table_model(args.table_model)
    latency = model.converter.latency_steps * DT if model.converter.enabled else 0.0
    f = np.logspace(np.log10(0.1), np.log10(50.0), 200)
    w = 2 * np.pi * f
    s = 1j * w
    target = TABLE_K0 / TABLE_M0 / (s * s + TABLE_C0 / TABLE_M0 * s + TABLE_K0 / TABLE_M0) \
        * np.exp(-s * TABLE_DELAY)
    m = model.mass

    def error(x: np.ndarray, delay: float) -> np.ndarray:
        ga, ca, ka = np.exp(x)
        g = loop_response(w, m, ga, ca, ka) * np.exp(-s * (delay + latency))
        r = (g - target) / np.abs(target)
        return np.concatenate([r.real, r.imag])

    def rms(x: np.ndarray, delay: float) -> float:
        return float(np.sqrt(np.mean(error(x, delay) ** 2) * 2))

    start = np.log([INNER_LOOP_ACTUATOR[k] for k in ('ga', 'ca', 'ka')])
    print(f'target    Eq. 16: {TABLE_K0 / TABLE_M0:.0f} / (s^2 + {TABLE_C0 / TABLE_M0:.2f} s + {TABLE_K0 / TABLE_M0:.0f}), '
          f'delay {TABLE_DELAY * 1e3:g} ms; the model\'s converter latency {latency * 1e3:g} ms')
    print(f'inner-loop level (ga {INNER_LOOP_ACTUATOR["ga"]:.0f}, ca {INNER_LOOP_ACTUATOR["ca"]:.0f}, ka '
          f'{INNER_LOOP_ACTUATOR["ka"]:.0f}) with the table delay {TABLE_DELAY * 1e3:g} ms: relative rms error '
          f'{rms(start, TABLE_DELAY):.3f}')
    best = None
    for steps in range(0, round(TABLE_DELAY / DT) + 1):
        delay = steps * DT
        fit = least_squares(error, start, args=(delay,), x_scale=1.0)
        e = rms(fit.x, delay)
        ga, ca, ka = np.exp(fit.x)
        print(f'delay {delay * 1e3:g} ms: ga {ga:.0f}, ca {ca:.0f} N s/m, ka {ka:.0f} N/m: relative rms error '
              f'{e:.3f}')
        if best is None or e < best[0]:
            best = (e, delay, ga, ca, ka)
    e, delay, ga, ca, ka = best
    print(f'best      delay {delay * 1e3:g} ms, ga {ga:.2f}, ca {ca:.2f}, ka {ka:.2f} (relative rms error {e:.3f})')
    if args.out:
        act = model.actuator
        gain = ga / act.force_constant
        fitted = replace(model, name=f'{model.name}, inner loop fitted to Eq. 16 (bench/fit_table_model.py)',
                         delay=delay, suspension_damping=round(float(ca), 2),
                         suspension_stiffness=round(float(ka), 2),
                         actuator=replace(act, amplifier_gain=round(float(gain), 4)))
        write_table_model(fitted, args.out)
        print(f'written   {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
