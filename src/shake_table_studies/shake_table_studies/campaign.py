"""Campaigns: a matrix of cases run offline or on the graph, resumable, in parallel, tabulated like the paper.

Matrices: ``table1`` (offline simulation, Section 3), ``table2`` (NDE on the wall-clock graph, Section 4.1),
``table3`` (the table carrying the steel structure, mounted mode, Section 4.2; the controller model is built
from the Eq. 17 parameters until identification provides it), or a YAML file::

    runner: simulate            # simulate | lockstep | wall (default for every case)
    record: path/to/record.AT2  # default for every case
    window: [0, 40]
    cases:
      - {amplitude: 0.5, structure: nonlinear, controller: nsbc}
      - {amplitude: 0.8, structure: nonlinear, controller: ibc, runner: lockstep, mode: nde}
      - {amplitude: 0.8, structure_model: ../examples/structures/shear3.yaml, controller: nsbc, mode: nde}
      - amplitude: 0.8
        mode: nde
        controller:                   # a controller with a parameter grid: each combination is a controller of
          name: ../examples/controllers/tvc.py    # its own in the table, labelled by its values ("tvc kp=2")
          params: {ka: 0.0}           # fixed
          grid: {kp: [1, 2, 4]}

A controller with a grid is the same form in a study file's ``controllers:`` list (``shake_table_studies.studies``).

The cases run as tasks on ``dask.distributed`` (:mod:`~shake_table_studies.engine`: a local cluster by default, or a
running scheduler). Each ended case leaves ``DIR/cases/<id>/result.json`` (and ``case.json``, the case itself:
``shake-table simulate --case`` or ``run --case`` reruns it alone); a rerun skips the finished ones (resume) and
runs the failed ones again. The studies (robustness, delay mismatch, records) are in
:mod:`~shake_table_studies.studies`.
"""

from __future__ import annotations

import csv
import functools
import json
import os
import re
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml

from metrics import strict_json
from nsbc_controller.registry import display_name, is_builtin, is_file, label
from numerical_structure.errors import StructureError
from numerical_structure.sdof import StructureParameters
from shake_table_experiment.case import Case, with_structure_model
from shake_table_experiment.errors import CaseError
from shake_table_experiment.formatting import ProgressLine
from shake_table_experiment.outputs import MARKER, mark_directory, refuse_other_kind
from shake_table_paper.results import TABLES
from table_plant.models import ACTUAL_STRUCTURE, ACTUAL_TABLE

RUNNERS = ('simulate', 'lockstep', 'wall')
CASE_KEYS = {'amplitude', 'structure', 'controller', 'controller_params', 'mode', 'runner', 'window', 'record',
             'units', 'noise', 'structure_model'}
#: The fields of a controller given as a mapping (a grid), in a campaign case or a study's controllers.
VARIANT_KEYS = {'name', 'params', 'grid'}


@dataclass(frozen=True)
class ControllerVariant:
    """A controller as a campaign or a study names it: its spec (a name or a file) and, for one combination of a
    parameter grid, its parameters and their text (``kp=2 ka=0.1``, empty for a plain controller)."""

    spec: str
    params: tuple[tuple[str, object], ...] = ()
    text: str = ''

    @property
    def key(self) -> str:
        """Its name in the tables and the scorecard: the spec, or for a grid's combination its label and values
        (``tvc kp=2``)."""
        return f'{label(self.spec)} {self.text}' if self.text else self.spec

    @property
    def slug(self) -> str:
        """Its part of a case id."""
        if not self.text:
            return label(self.spec)
        return label(self.spec) + '-' + re.sub(r'[^A-Za-z0-9._=-]+', '_', self.text.replace(' ', '-'))


def _value_text(value: object) -> str:
    return format(value, 'g') if isinstance(value, float) else str(value)


def expand_controller(entry: object, where: str, base: Path | None = None) -> list[ControllerVariant]:
    """A controller of a campaign case or a study: a name or a file (one variant), or a mapping ``{name: SPEC,
    params: {fixed}, grid: {NAME: [values]}}``, one variant per combination of the grid (the product, in the
    grid's order); a file relative to ``base``. CaseError naming ``where`` and the field."""
    import itertools

    def resolved(spec: str) -> str:
        if base is not None and is_file(spec) and not Path(spec).is_absolute():
            return str((base / spec).resolve())
        return spec
    if isinstance(entry, str):
        return [ControllerVariant(resolved(entry))]
    if not isinstance(entry, dict):
        raise CaseError(f'{where}: a controller is a name, a .py file or a mapping with name, params and grid, got '
                        f'{entry!r}')
    unknown = set(entry) - VARIANT_KEYS
    if unknown or not isinstance(entry.get('name'), str):
        raise CaseError(f'{where}: a controller mapping has name (required), params and grid; got '
                        f'{sorted(map(str, entry))}')
    spec = resolved(entry['name'])
    fixed, grid = entry.get('params') or {}, entry.get('grid') or {}
    if not isinstance(fixed, dict) or not isinstance(grid, dict):
        raise CaseError(f'{where}: {entry["name"]}: params must be a mapping of names to values and grid a mapping '
                        'of names to lists of values')
    if is_builtin(spec) and (fixed or grid):
        raise CaseError(f'{where}: {spec} is a built-in: it takes no params or grid (its settings are options)')
    for name, values in grid.items():
        if not isinstance(values, list) or not values or any(isinstance(v, (dict, list)) for v in values):
            raise CaseError(f'{where}: {entry["name"]}: grid.{name} must be a non-empty list of values, got '
                            f'{values!r}')
        if name in fixed:
            raise CaseError(f'{where}: {entry["name"]}: {name} is both in params and in grid')
    if not grid:
        return [ControllerVariant(spec, tuple(sorted(fixed.items())))]
    names = list(grid)
    out = []
    for combo in itertools.product(*(grid[n] for n in names)):
        values = dict(zip(names, combo))
        out.append(ControllerVariant(spec, tuple(sorted({**fixed, **values}.items())),
                                     ' '.join(f'{n}={_value_text(v)}' for n, v in values.items())))
    return out


def controller_key(row: dict) -> str:
    """A result row's controller as the tables group it (:attr:`ControllerVariant.key`)."""
    variant = row.get('variant')
    return f'{label(row["controller"])} {variant}' if variant else row['controller']


@dataclass(frozen=True)
class CampaignCase:
    """One row of a campaign."""

    case: Case
    runner: str
    label: str              # 'linear', 'nonlinear' or 'actual' (the paper's column), or a study's label
    name: str | None = None                     # the case's id when a study names it
    params: tuple[tuple[str, float], ...] = ()  # a study's drawn or swept parameters, written with the result
    variant: str = ''                           # a grid's combination of the controller (ControllerVariant.text)

    @property
    def case_id(self) -> str:
        """Directory name of the case."""
        if self.name:
            return self.name
        who = ControllerVariant(self.case.controller, text=self.variant).slug
        return f'{int(round(self.case.amplitude * 100))}pct-{self.label}-{who}-{self.case.mode}-{self.runner}'

    @property
    def key(self) -> tuple[float, str, str]:
        """Key into the paper's tables."""
        return (self.case.amplitude, self.label, self.case.controller)



def kobe_ns_path(root: Path | None = None) -> Path:
    """Where the JMA Kobe NS record of ``../shared`` is, seen from the project root (it may be absent)."""
    import os
    root = root or Path(os.environ.get('SHAKE_TABLE_ROOT') or Path(__file__).resolve().parents[3])
    return root.parent / 'shared' / 'data' / 'records' / 'kobe_jma_1995' / 'RSN1106_KOBE_KJM000.AT2'

def kobe_record(record: str | None) -> str:
    """``record``, or the JMA Kobe NS record of ``../shared``; CaseError when the file is not there."""
    path = Path(record) if record else kobe_ns_path()
    if not path.is_file():
        raise CaseError(f'record {path} not found: the paper matrices need JMA Kobe NS (pass --record FILE)')
    return str(path)


def paper_matrix(name: str, record: str | None = None) -> list[CampaignCase]:
    """The cases of paper Table 1, 2 or 3."""
    rec = kobe_record(record)
    if name == 'table1':
        return [CampaignCase(Case(record=rec, amplitude=a, structure=s, controller=c, window=(0.0, 40.0)),
                             'simulate', s) for (a, s, c) in TABLES['table1']]
    if name == 'table2':
        return [CampaignCase(Case(record=rec, amplitude=a, structure=s, controller=c, mode='nde', noise=None,
                                  window=(0.0, 40.0)), 'wall', s) for (a, s, c) in TABLES['table2']]
    if name == 'table3':
        structure = replace(ACTUAL_STRUCTURE, trilinear=StructureParameters().trilinear)
        return [CampaignCase(Case(record=rec, amplitude=a, structure='nonlinear', controller=c, mode='mounted',
                                  table=ACTUAL_TABLE, structure_params=structure, window=(0.0, 40.0)),
                             'simulate', 'actual') for (a, _s, c) in TABLES['table3']]
    raise CaseError(f'unknown matrix {name!r}: use table1, table2, table3 or a YAML file')


#: A controller as a table names it (``nsbc_controller.registry.display_name``).
controller_text = display_name


def file_matrix(path: Path) -> list[CampaignCase]:
    """Cases of a campaign YAML file (see the module docstring)."""
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise CaseError(f'{path}: cannot read the campaign file: {err}') from err
    if not isinstance(doc, dict) or not isinstance(doc.get('cases'), list) or not doc['cases']:
        raise CaseError(f'{path}: needs a non-empty list "cases"')
    defaults = {k: v for k, v in doc.items() if k != 'cases'}
    out = []
    for i, entry in enumerate(doc['cases'], start=1):
        if not isinstance(entry, dict):
            raise CaseError(f'{path}: case {i} is not a mapping')
        spec = {**defaults, **entry}
        unknown = set(spec) - CASE_KEYS
        if unknown:
            raise CaseError(f'{path}: case {i}: unknown field(s) {sorted(unknown)}; allowed: {sorted(CASE_KEYS)}')
        runner = spec.pop('runner', 'simulate')
        if runner not in RUNNERS:
            raise CaseError(f'{path}: case {i}: runner must be one of {RUNNERS}, got {runner!r}')
        window = spec.pop('window', None)
        noise = spec.pop('noise', True)
        model_file = spec.pop('structure_model', None)
        variants = expand_controller(spec.pop('controller', 'nsbc'), f'{path}: case {i}', path.parent)
        if not isinstance(spec.get('controller_params', {}), dict):
            raise CaseError(f'{path}: case {i}: controller_params must be a mapping of names to values')
        if 'amplitude' in spec:
            spec['amplitude'] = float(spec['amplitude'])
        for v in variants:
            params = {**spec.get('controller_params', {}), **dict(v.params)}
            case = Case(window=tuple(float(w) for w in window) if window else None,
                        **{**spec, 'controller': v.spec, 'controller_params': params})
            if noise is False:
                case = replace(case, noise=None)
            try:
                if model_file:                  # relative to the campaign file
                    case = with_structure_model(case, (path.parent / model_file)
                                                if not Path(model_file).is_absolute() else model_file)
                case.validate()
            except CaseError as err:
                raise CaseError(f'{path}: case {i}: {err}') from err
            except StructureError as err:
                raise CaseError(f'{path}: case {i}: {err}') from err
            out.append(CampaignCase(case, runner, Path(model_file).stem if case.structure_file else case.structure,
                                    variant=v.text))
    return out


def run_one(item: CampaignCase, out_dir: Path) -> dict:
    """Run one case (on a worker of the campaign engine) and return its result.

    A graph case writes its run directory into ``out_dir/cases/<id>/run`` (a file system the workers share with
    the client, on a cluster); the result and the case file are written by the client (:func:`run_campaign`).
    """
    if item.runner == 'simulate':
        from shake_table_experiment.simulation import simulate
        r = simulate(item.case)
        return {'S_f': r.scores.s_f, 'S_t': r.scores.s_t, 'status': r.status, 'reason': r.reason, 'steps': r.steps,
                'exit_code': r.exit_code, **tracking(r)}
    return _run_graph_case(item, out_dir)


def tracking(result) -> dict:
    """What a benchmark scores beside S_t and S_f (``shake_table_studies.benchmark``): the RTHS benchmark's J1-J3
    on the table acceleration (``metrics.tracking``), the peak command and command rate."""
    from metrics.tracking import tracking_criteria
    from shake_table_experiment.choices import DT
    if result.steps < 2 or not np.any(result.reference):
        return {}
    j = tracking_criteria(result.reference, result.acceleration, DT)
    return {'J1_delay_ms': j.delay_ms, 'J2_rms_error_pct': j.rms_error_pct, 'J3_peak_error_pct': j.peak_error_pct,
            'peak_command_mm': 1e3 * float(np.max(np.abs(result.command))),
            'peak_command_rate_m_s': float(np.max(np.abs(np.diff(result.command)))) / DT}


#: A graph case's run may take this long beyond five times its duration before it is killed (its own supervisor
#: bounds every wait of the run; this bounds the worker's wait for the run).
GRAPH_CASE_SLACK_S = 180.0


def _run_graph_case(item: CampaignCase, out_dir: Path) -> dict:
    """``shake-table run --case`` of the case in a process of its own: a run installs its signal handlers (a
    Dask worker runs tasks in threads) and is the very command a user reruns it with."""
    import shutil
    import subprocess
    import sys

    from shake_table_experiment.case import case_to_json
    case_dir = out_dir / 'cases' / item.case_id
    run_dir = case_dir / 'run'
    if run_dir.exists():            # what an earlier attempt that did not finish left behind
        shutil.rmtree(run_dir)
    case_dir.mkdir(parents=True, exist_ok=True)
    case_file = case_dir / 'case.json'
    case_file.write_text(json.dumps(case_to_json(item.case), indent=1))
    clock = 'lockstep' if item.runner == 'lockstep' else 'wall'
    # Grouped: the launch that keeps every answer within its tick (and the 10 ms watchdog), in processes the
    # supervisor can bound (a node that dies or hangs ends the case, named).
    command = [sys.executable, '-m', 'shake_table_bringup.cli', 'run', '--case', str(case_file), '--clock', clock,
               '--launch', 'grouped', '--out', str(run_dir)]
    timeout = GRAPH_CASE_SLACK_S + 5.0 * item.case.reference().acceleration.size * 1e-3
    log = case_dir / 'run.log'
    with open(log, 'w') as f:
        try:
            code = subprocess.run(command, stdout=f, stderr=subprocess.STDOUT, timeout=timeout).returncode
        except subprocess.TimeoutExpired:
            raise CaseError(f'the run did not end within {timeout:.0f} s (killed; its log: {log})') from None
    summary_path = run_dir / 'summary.json'
    if not summary_path.is_file():
        tail = log.read_text().strip().splitlines()[-3:]
        raise CaseError(f'the run wrote no summary (exit status {code}): {" / ".join(tail)}')
    s = json.loads(summary_path.read_text())
    return {**{k: s.get(k) for k in ('S_f', 'S_t', 'status', 'reason', 'steps', 'late_steps', 'lost_messages',
                                     'mean_rate_hz', 'exit_code')}, **_bag_tracking(run_dir / 'bag')}


def _bag_tracking(bag: Path) -> dict:
    """:func:`tracking` of a graph case from its bag: the table's acceleration and applied command against the run's
    own reference, as for a simulated case. Empty where a step is missing (J1-J3 need every one) or no bag was
    kept."""
    from types import SimpleNamespace

    from metrics.analysis import read_run
    if not (bag / 'metadata.yaml').is_file():
        return {}
    run = read_run(bag)
    n = run.steps_run
    if run.state is None or n < 2:
        return {}
    acc, cmd = run.state.fields['acceleration'][:n], run.state.fields['command'][:n]
    ref = run.reference_of(n)
    if ref is None or np.isnan(acc).any() or np.isnan(ref).any() or np.isnan(cmd).any():
        return {}
    return tracking(SimpleNamespace(steps=n, reference=ref, acceleration=acc, command=cmd))


def describe_result(item: CampaignCase, result: dict) -> dict:
    """``result`` with the case's identity and parameters: what ``table.csv`` and the summaries are built from;
    ``case_key`` (:func:`case_key`) is what a rerun compares to keep it."""
    return {**result, 'id': item.case_id, 'amplitude': item.case.amplitude, 'label': item.label,
            'controller': item.case.controller, 'variant': item.variant, 'mode': item.case.mode,
            'runner': item.runner, 'params': dict(item.params), 'case_key': case_key(item)}


def case_key(item: CampaignCase) -> str:
    """The content of a case: a SHA-256 of the case as its ``case.json`` writes it, the runner, the study's
    parameters and the content of every file it reads (the record, a structure file, a played command, a
    controller file).

    A campaign rerun into the same directory keeps a case only when its key is the same: a case with the same id
    but another seed's draws, another record or an edited record file is run again.
    """
    import hashlib

    from shake_table_experiment.case import case_to_json
    case = item.case
    read = (('record', case.record), ('structure_file', case.structure_file), ('playback', case.playback),
            ('controller', case.controller if is_file(case.controller) else None))
    files = {name: _file_digest(path) for name, path in read if path}
    doc = {'case': case_to_json(case), 'runner': item.runner, 'params': [list(p) for p in item.params],
           'files': files}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def _file_digest(path: str) -> str:
    """SHA-256 of a file's content ('missing' when it cannot be read: the case itself will say why)."""
    p = Path(path)
    try:
        stat = p.stat()
    except OSError:
        return 'missing'
    return _digest_cached(str(p.resolve()), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=256)
def _digest_cached(path: str, _mtime_ns: int, _size: int) -> str:
    import hashlib
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return 'missing'


def run_campaign(items: list[CampaignCase], out_dir: Path, jobs: int | None = None, paper: dict | None = None,
                 progress: Callable[[CampaignProgress], None] | None = None, scheduler: str | None = None,
                 scheduler_file: str | None = None, wall_jobs: int = 1,
                 writer: Callable[[list[dict], Path], None] | None = None) -> list[dict]:
    """Run (or resume) ``items`` on the campaign engine and write the tables into ``out_dir``.

    Parameters
    ----------
    items : list of CampaignCase
        The cases; their ids must be unique.
    out_dir : Path
        ``cases/<id>/result.json`` and ``case.json`` per case (a finished one is kept and not run again; a failed
        one is run again), then ``table.md``, ``table.csv``, ``table.png`` (or the study's ``writer``).
    jobs : int, optional
        Worker processes of the local cluster (default: one per core); ignored with a scheduler.
    scheduler, scheduler_file : str, optional
        A running ``dask scheduler`` to use instead of a local cluster
        (:func:`~shake_table_studies.engine.open_client`).
    wall_jobs : int
        Wall-clock graph cases in flight at once.
    writer : callable, optional
        ``writer(rows, out_dir)`` instead of the paper-style tables (the studies').

    Returns
    -------
    list of dict
        One result per item, in the items' order (:func:`describe_result`).
    """
    ids = [item.case_id for item in items]
    if len(set(ids)) != len(ids):
        twice = sorted({i for i in ids if ids.count(i) > 1})
        raise CaseError(f'the matrix has cases with the same id: {twice[:5]}: give them distinct settings')
    refuse_other_kind(out_dir, 'campaign')
    results: dict[str, dict] = {}      # out_dir is made by the first result: a cluster never reached leaves nothing
    todo, changed = [], []
    for item in items:
        done = out_dir / 'cases' / item.case_id / 'result.json'
        try:
            kept = json.loads(done.read_text()) if done.is_file() else None
        except ValueError:
            kept = None                 # unreadable: the case runs again
        if kept is not None and kept.get('case_key') != case_key(item):
            changed.append(item.case_id)  # the same id, another case (seed, record, settings): it runs again
            kept = None
        if kept is not None and kept.get('status') != 'failed':
            results[item.case_id] = kept
        else:
            todo.append(item)
    state = CampaignProgress(total=len(items), kept=len(results), todo=len(todo))
    if changed:
        state.notes.append(f'{len(changed)} case(s) in {out_dir} were run before with other settings (another seed, '
                           f'record, file content or version), so they run again: '
                           f'{", ".join(changed[:3])}{", ..." if len(changed) > 3 else ""}')
    current = {item.case_id for item in items}
    others = sorted(d.name for d in (out_dir / 'cases').iterdir() if d.is_dir() and d.name not in current) \
        if (out_dir / 'cases').is_dir() else []
    if others:
        state.notes.append(f'{len(others)} case(s) in {out_dir}/cases are not part of this campaign and are left out '
                           f'of its tables: {", ".join(others[:3])}{", ..." if len(others) > 3 else ""}')
    if progress:
        progress(state)
    if todo:
        from shake_table_experiment.case import case_to_json
        from shake_table_studies.engine import open_client, run_cases

        def finish(item: CampaignCase, result: dict) -> None:
            row = describe_result(item, result)
            case_dir = out_dir / 'cases' / item.case_id
            case_dir.mkdir(parents=True, exist_ok=True)
            (case_dir / 'case.json').write_text(json.dumps(case_to_json(item.case), indent=1))
            tmp = case_dir / 'result.json.tmp'          # written whole, then renamed: never half a result
            tmp.write_text(strict_json.dumps(row, indent=2))
            tmp.replace(case_dir / 'result.json')
            results[item.case_id] = row
            state.record(row)
            if progress:
                progress(state)
        with open_client(jobs or os.cpu_count() or 1, scheduler, scheduler_file) as client:
            run_cases(client, todo, out_dir, finish, wall_jobs, run=run_one)
    ordered = [results[item.case_id] for item in items]
    out_dir.mkdir(parents=True, exist_ok=True)
    if not (out_dir / MARKER).is_file():       # (a campaign cut short is known by its cases/ meanwhile)
        mark_directory(out_dir, 'campaign', out_dir.name)
    if writer is None:
        write_tables(ordered, out_dir, paper)
    else:
        writer(ordered, out_dir)
    return ordered


@dataclass
class CampaignProgress:
    """Where a campaign is: cases kept from an earlier run, done, aborted (an interlock tripped: scored only up
    to the trip) and failed in this one, and the time left."""

    total: int
    kept: int
    todo: int
    done: int = 0
    failed: int = 0
    aborted: int = 0
    last: str = ''
    started: float = field(default_factory=time.monotonic)
    notes: list[str] = field(default_factory=list)   # said once, before the progress bar (changed cases ...)

    def record(self, row: dict) -> None:
        """Count one ended case."""
        self.done += 1
        if row['status'] == 'failed':
            self.failed += 1
            self.last = f"{row['id']}: failed: {row.get('error', '')}"[:160]
        else:
            self.aborted += row['status'] != 'finished'
            self.last = (f"{row['id']}: S_f {score_text(row['S_f'])} / S_t {score_text(row['S_t'])}"
                         + ('' if row['status'] == 'finished' else f" ({row['status']})"))

    @property
    def eta_s(self) -> float | None:
        """Estimated seconds left (the mean time per case of this run so far), None before the first case."""
        if not self.done:
            return None
        return (time.monotonic() - self.started) / self.done * (self.todo - self.done)


def score_text(value, spec: str = '.2f') -> str:
    """A score as text: 'n/a' for a case that has none (aborted, or S_f of an incomplete bag)."""
    return 'n/a' if value is None or not np.isfinite(value) else format(value, spec)


def write_tables(rows: list[dict], out_dir: Path, paper: dict | None) -> None:
    """The paper-style table (S_f / S_t per amplitude and case) as markdown, CSV and a PNG grid."""
    def ref(r):
        return paper.get((r['amplitude'], r['label'], r['controller'])) if paper else None
    lines = ['| amp | structure | controller | mode | runner | here S_f / S_t | paper S_f / S_t |',
             '|---|---|---|---|---|---|---|']
    table = [('amplitude', 'structure', 'controller', 'mode', 'runner', 'S_f', 'S_t', 'paper_S_f', 'paper_S_t',
              'status', 'steps')]
    for r in rows:
        p = ref(r)
        # an aborted case is scored up to its trip only: never a cell like the others
        status = ('' if r['status'] == 'finished' else f" ({r['status']} at step {r.get('steps')}: scored up to it)"
                  if r['status'] == 'aborted' and r.get('steps') else f" ({r['status']})")
        lines.append(f"| {100 * r['amplitude']:g} % | {r['label']} | {controller_text(controller_key(r))} | "
                     f"{r['mode']} | {r['runner']} | {score_text(r['S_f'])} / {score_text(r['S_t'])}{status} | "
                     f"{f'{p[0]:.2f} / {p[1]:.2f}' if p else '-'} |")
        table.append((r['amplitude'], r['label'], controller_key(r), r['mode'], r['runner'], score_text(r['S_f'], '.4f'),
                      score_text(r['S_t'], '.4f'), p[0] if p else '', p[1] if p else '', r['status'],
                      r.get('steps') or ''))
    (out_dir / 'table.md').write_text('\n'.join(lines) + '\n')
    with open(out_dir / 'table.csv', 'w', newline='') as f:
        csv.writer(f, lineterminator='\n').writerows(table)
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(12, 0.5 * len(rows) + 2.5), sharey=True)
    labels = [f"{100 * r['amplitude']:g} % {r['label']} {controller_text(controller_key(r))}" for r in rows]
    y = np.arange(len(rows))
    for ax, key, idx in ((axes[0], 'S_f', 0), (axes[1], 'S_t', 1)):
        ax.barh(y - 0.2, [np.nan if r[key] is None else r[key] for r in rows], height=0.4, color='tab:blue',
                label='here')
        papers = [ref(r)[idx] if ref(r) else np.nan for r in rows]
        ax.barh(y + 0.2, papers, height=0.4, color='0.6', label='paper')
        ax.set_xlim(50, 100)
        ax.set_xlabel(f'{key} [%]')
        ax.grid(alpha=0.3, axis='x')
    axes[0].set_yticks(y, labels)
    axes[0].invert_yaxis()
    runners = sorted({r['runner'] for r in rows})
    fig.suptitle(f"{out_dir.name}: S_f and S_t of {len(rows)} cases ({', '.join(runners)}) beside the paper")
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc='lower center', ncol=2, frameon=False)   # below the bars, never over them
    fig.tight_layout(rect=(0, 0.06, 1, 0.95))
    fig.savefig(out_dir / 'table.png', dpi=100)
    plt.close(fig)


def progress_printer(stream=None) -> Callable[[CampaignProgress], None]:
    """A progress bar of a campaign: cases done / failed / total and the estimated time left
    (:class:`~shake_table_experiment.formatting.ProgressLine`)."""
    line = ProgressLine(stream)
    said: set[str] = set()

    def show(p: CampaignProgress) -> None:
        for note in p.notes:
            if note not in said:
                said.add(note)
                print(f'note      {note}', file=stream or sys.stdout, flush=True)
        ended = p.kept + p.done
        width = 30
        fill = int(width * ended / p.total) if p.total else width
        eta = p.eta_s
        left = '' if eta is None or p.done == p.todo else f', ~{_duration(eta)} left'
        kept = f', {p.kept} kept from an earlier run' if p.kept else ''
        aborted = f', {p.aborted} aborted' if p.aborted else ''
        line(f"[{'#' * fill}{'.' * (width - fill)}] {ended}/{p.total} done{aborted}, {p.failed} failed{kept}{left}"
             + (f'  {p.last}' if p.last else ''))
        if ended == p.total:
            line.close()
    return show


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    if seconds < 60:
        return f'{seconds} s'
    if seconds < 3600:
        return f'{seconds // 60} min {seconds % 60:02d} s'
    return f'{seconds // 3600} h {seconds % 3600 // 60:02d} min'
