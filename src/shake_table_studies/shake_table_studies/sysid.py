"""``shake-table sysid``: identify the table through the graph, like the paper's Section 4.1.1 and 4.2.1.

Band-limited white noise is played open loop through the nsbc_controller node (``playback``), the run is
recorded to a bag like any other, and the frequency response displacement / command (H1, with coherence) read
from the bag is fitted with a rational transfer function plus a pure delay. ``model.yaml`` is what
``simulate --model`` and ``run --model`` take as the controller's linear model.

Delay convention: the command of step k is held during the step and the displacement is sampled at its end,
so the fitted delay is the table's pure delay minus half a step (3.5 ms for the 4 ms table).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from metrics.analysis import read_run
from nsbc_controller.identification import (bare_table_parameters, excitation, fit_transfer_function, frf_h1,
                                             mounted_table_parameters)
from shake_table_experiment.case import Case
from shake_table_experiment.choices import DT
from shake_table_experiment.choices import MAX_ORDER
from shake_table_experiment.errors import CaseError
from table_plant.models import ACTUAL_STRUCTURE, ACTUAL_TABLE
from table_plant.noise import PAPER_NOISE
from table_plant.physical import TableModel

#: Default (denominator, numerator) orders: Eq. 16 for the bare table, Eq. 17 for the mounted one.
ORDERS = {'bare': (2, 0), 'mounted': (4, 2)}
#: The largest denominator order ``--order`` may ask for.


def sysid_case(plant: str, playback: Path, friction: float = 0.0) -> Case:
    """The identification case: bare table (Eq. 16) or the table carrying the steel structure (Eq. 17)."""
    if plant == 'bare':
        return Case(mode='bare', playback=str(playback), noise=PAPER_NOISE,
                    table=replace(Case().table, friction=friction))
    if plant == 'mounted':
        return Case(mode='mounted', structure='linear', playback=str(playback), noise=PAPER_NOISE,
                    table=replace(ACTUAL_TABLE, friction=friction), structure_params=ACTUAL_STRUCTURE)
    raise CaseError(f'plant must be bare or mounted, got {plant!r}')


def identify(plant: str, out_dir: Path, amplitude_mm: float = 15.0, band: tuple[float, float] = (0.1, 50.0),
             duration: float = 180.0, order: int | None = None, clock: str = 'lockstep', seed: int = 0,
             segment: float = 20.0, friction: float = 0.0, table_backend: str = 'simulated',
             target: str = '127.0.0.1:9870', structure_model: str | None = None,
             table_model: TableModel | None = None) -> dict:
    """Run an identification and write ``model.yaml``, ``sysid.json`` and ``frf.png`` into ``out_dir``.

    With ``table_backend='udp'`` the excitation is played on the target at ``target`` (a real table). With
    ``structure_model`` the bare table is disturbed by that structure in an NDE, and the fit (by default order 4,
    numerator 2: the table and the structure's first mode, the form of Eq. 17 and of the controller's model of a
    structure) is the controller's model of runs with that structure. With ``table_model`` the table is that
    physical table (its sensors' noise instead of the added noise).
    """
    from shake_table_launch.launch import run_graph
    if not 0.0 < amplitude_mm <= 200.0:
        raise CaseError(f'--amplitude-mm must be in (0, 200], got {amplitude_mm}')
    if order is not None and not 1 <= order <= MAX_ORDER:
        raise CaseError(f'--order must be in [1, {MAX_ORDER}], got {order}')
    if plant not in ORDERS:
        raise CaseError(f'plant must be bare or mounted, got {plant!r}')
    if table_model is not None and friction:
        raise CaseError('--friction is the equivalent table\'s; a table model has its own (friction: in the model '
                        'file)')
    out_dir.mkdir(parents=True, exist_ok=True)
    u = excitation(duration, DT, band, amplitude_mm * 1e-3, seed)
    playback = out_dir / 'excitation.npy'
    np.save(playback, u)
    case = sysid_case(plant, playback, friction)
    if table_model is not None:
        case = replace(case, table_model=table_model, noise=None)
    if structure_model:
        if plant != 'bare':
            raise CaseError('--structure-model identifies the bare table disturbed by the structure (NDE): give '
                            '--plant bare')
        from shake_table_experiment.case import with_structure_model
        case = with_structure_model(replace(case, mode='nde'), structure_model)
    outcome = run_graph(case, out_dir / 'run', clock=clock, launch='grouped', table_backend=table_backend,
                        target=target)
    if outcome.summary.get('status') != 'finished':
        raise CaseError(f'identification run did not finish: {outcome.summary.get("reason")}')
    state = read_run(outcome.out_dir / 'bag').state.fields
    frf = frf_h1(state['command'], state['displacement'], DT, segment=segment)
    if order is None and structure_model:
        order = 4          # the table and the structure's first mode, as the controller's model (Eq. 17's form)
    n_den, n_num = ORDERS[plant] if order is None else (order, max(0, order - 2))
    model = fit_transfer_function(frf, n_den, n_num, band_hz=band)
    if (n_den, n_num) == (2, 0):
        derived = bare_table_parameters(model, case.table.m0)
    elif (n_den, n_num) == (4, 2):
        derived = mounted_table_parameters(model, case.table.m0)
    else:
        derived = {}
    result = {'plant': plant, 'structure_model': structure_model, 'amplitude_mm': amplitude_mm,
              'friction_N': friction, 'band_hz': list(band), 'duration_s': duration,
              'table_model': table_model.describe() if table_model is not None else None,
              'numerator': model.num.tolist(), 'denominator': model.den.tolist(), 'delay_s': model.delay,
              'delay_convention': 'table delay minus half a step (held command, end-of-step displacement)',
              'fit_error': model.fit_error, 'derived_parameters': derived,
              'mean_coherence_in_band': float(np.mean(frf.coherence[(frf.freqs >= band[0]) & (frf.freqs <= band[1])]))}
    (out_dir / 'sysid.json').write_text(json.dumps(result, indent=2))
    # tau_bar for the controller: the table delay, i.e. the fitted delay plus the half step of the hold
    model_delay = round((model.delay + 0.5 * DT) / DT) * DT
    (out_dir / 'model.yaml').write_text(yaml.safe_dump({
        'numerator': model.num.tolist(), 'denominator': model.den.tolist(), 'model_delay': model_delay,
        'source': f'shake-table sysid --plant {plant} --amplitude-mm {amplitude_mm:g}'
                  + (f' --structure-model {structure_model}' if structure_model else '')}, sort_keys=False))
    _plot(frf, model, band, out_dir / 'frf.png', f'{plant} table, {amplitude_mm:g} mm excitation')
    return result


def load_model(path: str | Path) -> tuple[tuple[tuple[float, ...], tuple[float, ...]], float | None]:
    """Read ``model.yaml``: ((numerator, denominator), model delay or None)."""
    p = Path(path)
    try:
        doc = yaml.safe_load(p.read_text())
        num = tuple(float(v) for v in doc['numerator'])
        den = tuple(float(v) for v in doc['denominator'])
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as err:
        raise CaseError(f'{p}: not a model file with numerator and denominator lists ({err})') from err
    delay = doc.get('model_delay')
    from nsbc_controller.errors import ControllerError
    from nsbc_controller.linear_model import DiscreteAccelerationModel
    try:                                        # the model the controller would build from it, checked now
        DiscreteAccelerationModel(num, den, DT)
    except ControllerError as err:
        raise CaseError(f'{p}: {err}') from err
    return (num, den), (float(delay) if delay is not None else None)


def with_model(case: Case, path: str | Path) -> Case:
    """``case`` with the controller's linear model (and model delay) taken from ``model.yaml``."""
    tf, delay = load_model(path)
    settings = case.settings if delay is None else replace(case.settings, model_delay=delay)
    return replace(case, model_tf=tf, settings=settings)


def _plot(frf, model, band, path: Path, title: str) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    sel = (frf.freqs >= band[0]) & (frf.freqs <= band[1])
    f = frf.freqs[sel]
    fit = model.response(f)
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    axes[0].loglog(f, np.abs(frf.response[sel]), color='0.3', lw=0.8, label='measured (H1)')
    axes[0].loglog(f, np.abs(fit), color='tab:red', lw=1.2, label='fitted')
    axes[0].set_ylabel('|y0 / u| [-]')
    axes[0].legend()
    axes[1].semilogx(f, np.degrees(np.unwrap(np.angle(frf.response[sel]))), color='0.3', lw=0.8)
    axes[1].semilogx(f, np.degrees(np.unwrap(np.angle(fit))), color='tab:red', lw=1.2)
    axes[1].set_ylabel('phase [deg]')
    axes[2].semilogx(f, frf.coherence[sel], color='tab:blue', lw=0.8)
    axes[2].set_ylabel('coherence [-]')
    axes[2].set_ylim(0.0, 1.05)                 # a coherence of 1 - 1e-12 would get an offset axis otherwise
    axes[2].set_xlabel('frequency [Hz]')
    for ax in axes:
        ax.grid(alpha=0.3, which='both')
    axes[0].set_title(f'{title}: delay {model.delay * 1e3:.2f} ms, fit error {model.fit_error:.3f}', fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
