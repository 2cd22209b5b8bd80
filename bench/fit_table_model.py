"""Benchmark (not a test): fit a table model's inner loop to the paper's identification (Eq. 16, with its delay).

    scripts/bench bench/fit_table_model.py [--table-model FILE] [--identified] [--out FILE]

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

``--identified`` goes on from there: Eq. 16 is not the real table's response but what the paper's identification
made of it - a second-order fit of a higher-order loop, with friction and sensors in it. So the second stage fits
``ga, ca, ka`` so that the *identification* of the whole model (every effect of the file on, offline: the sysid
excitation of ``shake-table sysid`` at 15 mm, 60 s, H1 and the same second-order fit with delay) is Eq. 16, as the
real table's was - Eq. 16 with its delay less half a step, what this identification makes of a table whose
response is Eq. 16 (the held command). Both whole-step delays 0 and 1 ms are tried; then it identifies the fitted
model at 5 mm, which the fit never saw.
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


def with_inner_loop(model, ga: float, ca: float, ka: float, delay: float | None = None):
    """``model`` with the inner loop's actuator gain ``ga`` (as the amplifier's gain, ``ga / Kf``), suspension
    ``ca, ka`` and, given, the table's pure delay."""
    act = model.actuator
    out = replace(model, suspension_damping=float(ca), suspension_stiffness=float(ka),
                  actuator=replace(act, amplifier_gain=float(ga / act.force_constant)))
    return out if delay is None else replace(out, delay=delay)


def identified(model, amplitude_mm: float = 15.0, duration: float = 60.0, seed: int = 0):
    """The offline identification of ``model`` as ``shake-table sysid --table-model`` makes it through the graph
    (lockstep equals offline): the seeded excitation played as the command, H1 of the measured displacement over
    the command, the second-order fit with delay. Returns the FittedModel."""
    from nsbc_controller.identification import excitation, fit_transfer_function, frf_h1
    from table_plant.physical import PhysicalTable
    u = excitation(duration, DT, (0.1, 50.0), amplitude_mm * 1e-3, seed)
    table = PhysicalTable(model, DT)
    y = np.array([table.step(float(c)).displacement for c in u])
    return fit_transfer_function(frf_h1(u, y, DT), 2, 0, band_hz=(0.1, 50.0))


def describe(fit) -> str:
    """A fitted second-order model as the docs write it."""
    num, den = fit.num, fit.den
    return f'{num[0]:.0f} / (s^2 + {den[1]:.2f} s + {den[2]:.0f}), {fit.delay * 1e3:.2f} ms'


def fit_identified(model, ga: float, ca: float, ka: float, w: np.ndarray, target: np.ndarray):
    """``ga, ca, ka`` such that the identification of ``model`` (every effect on) is ``target`` (Eq. 16) over
    ``w``; starts from the given values. Returns (ga, ca, ka, relative rms error, evaluations)."""
    import time
    count = [0]
    t0 = time.monotonic()

    def error(x):
        fit = identified(with_inner_loop(model, *np.exp(x)))
        r = (fit.response(w / (2 * np.pi)) - target) / np.abs(target)
        count[0] += 1
        print(f'[{count[0]}] ga {np.exp(x[0]):.0f}, ca {np.exp(x[1]):.0f}, ka {np.exp(x[2]):.0f}: identified '
              f'{describe(fit)}, relative rms error {np.sqrt(np.mean(np.abs(r) ** 2)):.4f} '
              f'({time.monotonic() - t0:.0f} s)', file=sys.stderr, flush=True)
        return np.concatenate([r.real, r.imag])

    sol = least_squares(error, np.log([ga, ca, ka]), diff_step=1e-3, xtol=1e-4, ftol=1e-4)
    ga, ca, ka = np.exp(sol.x)
    return float(ga), float(ca), float(ka), float(np.sqrt(np.mean(sol.fun ** 2) * 2)), count[0]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--table-model', default=str(ROOT / 'examples' / 'tables' / 'paper_electrodynamic.yaml'))
    p.add_argument('--identified', action='store_true',
                   help='then fit the identification of the whole model (every effect on) to Eq. 16 (module doc)')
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
    if args.identified:
        from concurrent.futures import ProcessPoolExecutor
        start_model = with_inner_loop(model, ga, ca, ka, delay)
        print(f'identified, the response fit with every effect on: 15 mm {describe(identified(start_model))}; '
              f'5 mm {describe(identified(start_model, 5.0))}')
        # What the identification makes of a table whose response is Eq. 16: its delay less half a step (the
        # command is held over a step, the displacement read at its end; docs/reproduction.md)
        held = target * np.exp(0.5 * DT * s)
        delays = (0.0, DT)
        with ProcessPoolExecutor(len(delays)) as pool:
            fits = list(pool.map(fit_identified, [replace(start_model, delay=d) for d in delays],
                                 [ga] * len(delays), [ca] * len(delays), [ka] * len(delays),
                                 [w] * len(delays), [held] * len(delays)))
        for d, (ga_, ca_, ka_, e_, n_) in zip(delays, fits):
            print(f'identified fit, delay {d * 1e3:g} ms ({n_} identifications): ga {ga_:.2f}, ca {ca_:.2f}, ka '
                  f'{ka_:.2f}: its identification is {e_:.4f} from Eq. 16 with {(TABLE_DELAY - 0.5 * DT) * 1e3:g} '
                  'ms (relative rms)')
        k = int(np.argmin([f[3] for f in fits]))
        delay = delays[k]
        ga, ca, ka, e2, _ = fits[k]
        fitted = with_inner_loop(start_model, ga, ca, ka, delay)
        print(f'best identified fit: delay {delay * 1e3:g} ms, ga {ga:.2f}, ca {ca:.2f}, ka {ka:.2f}; identified: '
              f'15 mm {describe(identified(fitted))}, 5 mm {describe(identified(fitted, 5.0))}; its own '
              f'response is {rms(np.log([ga, ca, ka]), delay):.3f} from Eq. 16')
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
