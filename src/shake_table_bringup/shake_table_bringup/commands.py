"""The handlers of the ``shake-table`` subcommands (imported only once the command line has been parsed).

Each handler imports what its command needs when it runs: ``target`` needs no numpy, ``analyze`` no controller.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import json
import os
import sys
from typing import TYPE_CHECKING

from metrics import strict_json
from shake_table_experiment.errors import CaseError
from shake_table_experiment.formatting import (ProgressLine, format_run_summary, format_scores, format_summary,
                                            json_default)
from shake_table_experiment.outputs import check_new_run_dir, check_output_dir, next_run_dir, point_latest
from table_plant.noise import PAPER_NOISE, SensorNoise

if TYPE_CHECKING:
    from shake_table_experiment.case import Case


def case_from(args: argparse.Namespace, mode: str | None) -> Case:
    """The case the options of ``simulate``/``run`` describe (or the case file of ``--case``); ``mode`` None is
    the command's default mode."""
    from shake_table_experiment.case import Case, on_actual_table
    if getattr(args, 'case', None):
        return _case_file(args, mode)
    mode = mode or args.default_mode
    if args.no_noise:
        noise: SensorNoise | None = None
    elif args.noise_seed is not None:
        noise = SensorNoise(PAPER_NOISE.displacement_std, PAPER_NOISE.acceleration_std, args.noise_seed)
    else:
        noise = PAPER_NOISE
    params = {}
    if args.controller_param or args.controller_params:
        from nsbc_controller.registry import parse_params
        params = parse_params(args.controller_param, args.controller_params)
    case = Case(record=args.record, units=args.units, amplitude=args.amplitude,
                window=tuple(args.window) if args.window else None, structure=args.structure,
                controller=args.controller, mode=mode, noise=noise, controller_params=params,
                window_taper=args.window_taper)
    if args.actual:
        case = on_actual_table(case)
    if getattr(args, 'structure_model', None):
        from shake_table_experiment.case import with_structure_model
        case = with_structure_model(case, args.structure_model)
    if args.model:
        from shake_table_studies.sysid import with_model
        case = with_model(case, args.model)
    if args.table_model:
        case = with_table_model(case, args.table_model, seed=args.noise_seed, silent=args.no_noise)
    if getattr(args, 'feedback_gain', None) is not None:
        from dataclasses import replace
        case = replace(case, settings=replace(case.settings, feedback_gain=args.feedback_gain))
    if hasattr(args, 'limit'):
        case = with_safety(case, args)
    return case


def load_table_model(path: str, seed: int | None = None, silent: bool = False):
    """The physical table of the model file ``path`` (its sensors' noise seeded by ``seed``, or silenced);
    CaseError names the file and the field."""
    from dataclasses import replace

    from table_plant.errors import TableModelError
    from table_plant.physical import read_table_model
    try:
        model = read_table_model(path)
    except TableModelError as err:
        raise CaseError(f'--table-model {err}') from None
    if seed is not None:
        model = replace(model, seed=seed)
    return model.silent() if silent else model


def with_table_model(case: Case, path: str, seed: int | None = None, silent: bool = False) -> Case:
    """``case`` on the physical table of the model file ``path`` (:func:`load_table_model`), without added
    noise: the model's sensors have theirs."""
    from dataclasses import replace
    return replace(case, table_model=load_table_model(path, seed, silent), noise=None)


def _case_file(args: argparse.Namespace, mode: str) -> Case:
    from shake_table_experiment.case import read_case
    given = sorted(option for dest, (option, default) in args.case_option_defaults.items()
                   if getattr(args, dest, default) != default)
    if given:
        raise CaseError(f'--case {args.case}: the case file sets the case; drop {", ".join(given)}')
    case = read_case(args.case)
    if mode is not None:
        raise CaseError(f'--case {args.case}: the case file sets the mode ({case.mode}); drop --mode')
    if getattr(args, 'feedback_gain', None) is not None:
        from dataclasses import replace
        case = replace(case, settings=replace(case.settings, feedback_gain=args.feedback_gain))
    if hasattr(args, 'limit'):
        case = with_safety(case, args)
    return case


def with_safety(case: Case, args: argparse.Namespace) -> Case:
    """The case with the interlock options of ``run`` (``--limit``, ``--ramp-time``, ``--watchdog-steps``)."""
    from dataclasses import replace

    from table_plant.safety import ACTIONS, DEFAULT_LIMITS, DIAGNOSTIC_PREFIX, is_diagnostic
    safety = case.safety
    for item in args.limit or ():
        name, sep, rest = item.partition('=')
        bound_text, _, action = rest.partition(':')
        diagnostic = is_diagnostic(name) and name[len(DIAGNOSTIC_PREFIX):].isidentifier()
        if not sep or (name not in DEFAULT_LIMITS and not diagnostic):
            raise CaseError(f'--limit {item!r}: expected NAME=BOUND[:ACTION] with NAME one of '
                            f'{", ".join(DEFAULT_LIMITS)}, or {DIAGNOSTIC_PREFIX}NAME for a diagnostic NAME of the '
                            'controller')
        try:
            bound = float(bound_text)
        except ValueError:
            unit = 'the controller\'s units' if diagnostic else DEFAULT_LIMITS[name].unit
            raise CaseError(f'--limit {item!r}: BOUND must be a number in {unit}') from None
        if action and action not in ACTIONS:
            raise CaseError(f'--limit {item!r}: ACTION must be one of {", ".join(ACTIONS)}')
        safety = safety.with_limit(name, bound, action or None)
    if args.ramp_time is not None:
        safety = replace(safety, ramp_time=args.ramp_time)
    if getattr(args, 'watchdog_steps', None) is not None:
        safety = replace(safety, watchdog_steps=args.watchdog_steps)
    return replace(case, safety=safety)


def cmd_simulate(args: argparse.Namespace) -> int:
    """Offline simulation of one case."""
    from shake_table_experiment.preflight import preflight
    from shake_table_experiment.simulation import simulate
    case = case_from(args, args.mode)
    checked = preflight(case, args.duration)   # run's checks: a case that run would refuse is refused here too
    for warning in checked.warnings:
        print(f'warning: {warning}', file=sys.stderr)
    line = ProgressLine(lines=False)            # a terminal only: simulate takes a second or two

    def progress(step: int, total: int) -> None:
        line(f'  simulating {step / 1000:6.1f} s of {total / 1000:.1f} s ({100.0 * step / total:3.0f} %)')
    reference, controller = checked.prepared
    # --duration: the first steps of the reference, as run plays them (the controller keeps the whole reference)
    result = simulate(case, None if args.json else progress, prepared=(reference[:checked.steps], controller))
    line.close()
    summary = result.summary()
    if args.json:
        print(strict_json.dumps(summary, default=json_default))
    else:
        print(format_summary(summary))
    for warning in summary.get('warnings', []):
        print(f'warning: {warning}', file=sys.stderr)
    if result.status != 'finished':
        print(f'shake-table simulate: error: the run {result.status}: {result.reason}', file=sys.stderr)
    return result.exit_code


def cmd_recover(args: argparse.Namespace) -> int:
    """Rebuild the bag of a recorder that was killed (docs/reliability.md)."""
    from metrics.errors import BagError
    from metrics.recovery import recover_bag
    try:
        r = recover_bag(args.bag)
    except BagError as err:
        raise CaseError(str(err)) from err
    print(f'recovered {r.messages} messages from {r.chunks} complete chunks ({r.truncated_bytes} bytes of a '
          f'partial record dropped): {r.bag}; the original is kept as {r.original}')
    for topic, n in sorted(r.per_topic.items()):
        print(f'  {topic}: {n}')
    return 0


def cmd_target(args: argparse.Namespace) -> int:
    """The stand-in real-time target (its own options: shake-table target --help)."""
    from table_plant.target import main as target_main
    return target_main(args.target_args)


def cmd_analyze(args: argparse.Namespace) -> int:
    """Analyse a run from its bag: analysis.json, signals.csv and PNG figures."""
    from pathlib import Path

    from metrics.analysis import analyze_bag
    from metrics.errors import BagError
    bag = Path(args.bag)
    if not (bag / 'metadata.yaml').is_file() and (bag / 'bag' / 'metadata.yaml').is_file():
        bag = bag / 'bag'                    # a run directory: its bag
    args.out = args.out or str(bag.parent / 'analysis')
    check_output_dir(args.out)
    try:
        result = analyze_bag(bag, args.out)
    except BagError as err:
        raise CaseError(str(err)) from err
    for w in result['warnings']:
        print(f'warning: {w}', file=sys.stderr)
    tr = result['tracking']
    diff = result.get('online_minus_bag')
    online = ('none in the bag' if diff is None else 'same to 1e-6' if all(
        abs(v) < 1e-6 for v in diff.values() if v is not None) else 'differs')
    print(f"scores    {format_scores(result)}   ({result['scored_steps']} steps; online scorer: {online})")
    if result['status'] != 'finished' and result.get('total_steps'):
        # an early trip scores the quiet start of the record: say so beside the numbers
        print(f"          of a run that {result['status']} at step {result['steps']} of {result['total_steps']} "
              f"({100 * result['steps'] / result['total_steps']:.0f} % of the reference): they score only the "
              "steps before the end, not the test")
    print(f"tracking  delay {tr['delay_estimate_ms']:.1f} ms, RMS error {tr['normalized_rms_error_pct']:.2f} %, "
          f"peak error {tr['normalized_peak_error_pct']:+.2f} %")
    print(f"written   {args.out}/analysis.json, signals.csv, {', '.join(result['figures'])}")
    return 0


def _with_controller_params(items: list, controllers: list[str], pairs: list[str], files: list[str]) -> list:
    """The benchmark's cases with ``--controller-param``/``--controller-params`` given to each controller of the
    contract among ``controllers`` (the built-in baselines run as they are); refused when there is none."""
    from dataclasses import replace

    from nsbc_controller.registry import is_builtin, parse_params
    contract = [c for c in controllers if not is_builtin(c)]
    if not contract:
        raise CaseError('--controller-param is for the controllers of the contract a benchmark examines '
                        '(--controller FILE.py or an installed name); the built-ins IBC and NSBC are its baselines '
                        'and run with their defaults (their own settings are simulate\'s and run\'s '
                        '--feedback-gain G and --model MODEL.yaml)')
    params = parse_params(pairs, files)
    return [replace(item, case=replace(item.case, controller_params=params))
            if item.case.controller in contract else item for item in items]


def cmd_benchmark(args: argparse.Namespace) -> int:
    """IBC, NSBC and the named controllers on the benchmark's cases, on the campaign engine (offline, or in the
    graph with ``--runner``); the scorecard."""
    import time
    from pathlib import Path

    from shake_table_experiment.outputs import OutputLock, refuse_other_kind
    from shake_table_studies.benchmark import benchmark_matrix, controllers_of, write_scorecard
    from shake_table_studies.campaign import controller_text, progress_printer, run_campaign
    if args.samples < 1:
        raise CaseError(f'--samples must be a whole number >= 1, got {args.samples}')
    controllers = controllers_of(args.controller)
    items = benchmark_matrix(controllers, args.samples, args.seed, args.record, tuple(args.groups), args.runner)
    if args.controller_param or args.controller_params:
        items = _with_controller_params(items, controllers, args.controller_param, args.controller_params)
    if args.table_model:
        from dataclasses import replace
        items = [replace(item, case=with_table_model(item.case, args.table_model)) for item in items]
    check_output_dir(args.out)
    out = Path(args.out)
    refuse_other_kind(out, 'campaign')
    t0 = time.monotonic()
    with OutputLock(out, 'campaign', 'benchmark'):
        print(f'benchmark {", ".join(controller_text(c) for c in controllers)}: {len(items)} cases '
              f'({", ".join(args.groups)}, {args.runner}) on '
              + (f'the cluster of {args.scheduler or args.scheduler_file}' if args.scheduler or args.scheduler_file
                 else f'a local cluster of {args.jobs or _cores()} worker process(es)') + f', into {out}/',
              flush=True)
        rows = run_campaign(items, out, jobs=args.jobs, progress=progress_printer(), scheduler=args.scheduler,
                            scheduler_file=args.scheduler_file, wall_jobs=args.wall_jobs, writer=write_scorecard)
    print((out / 'scorecard.md').read_text(), end='')
    print(f'written   {out}/scorecard.md, scorecard.json, scorecard.png ({time.monotonic() - t0:.0f} s)')
    failed = [r for r in rows if r['status'] != 'finished']
    for r in failed[:5]:
        print(f"not finished: {r['id']}: {r['status']}: {r.get('error') or r.get('reason') or ''}", file=sys.stderr)
    return 3 if failed else 0


def cmd_tune(args: argparse.Namespace) -> int:
    """An Optuna search of a controller's parameters over the benchmark's cases (shake_table_studies.tuning)."""
    import time
    from pathlib import Path

    from nsbc_controller.registry import is_file, parse_params
    from shake_table_studies.tuning import TuneSettings, parse_space, tune
    check_output_dir(args.out)
    # a file by its absolute path: the study's cases (its identity) are the same from another directory
    controller = str(Path(args.controller).resolve()) if is_file(args.controller) else args.controller
    settings = TuneSettings(controller=controller, space=parse_space(args.space), trials=args.trials,
                            out=Path(args.out), objective=args.objective, groups=tuple(args.groups),
                            samples=args.samples, seed=args.seed,
                            fixed=parse_params(args.controller_param, args.controller_params),
                            table_model=load_table_model(args.table_model) if args.table_model else None,
                            record=args.record, jobs=args.jobs, scheduler=args.scheduler)
    t0 = time.monotonic()
    try:
        # a line per trial as it ends, also into a pipe or a file (block-buffered otherwise: all at the end)
        report = tune(settings, lambda line: print(line, flush=True))
    except KeyboardInterrupt:
        print(f'interrupted: the finished trials are kept in {args.out}/study.db and its outputs written; the same '
              'command resumes', file=sys.stderr)
        raise
    out = Path(args.out)
    best = report['best']
    if best is None:
        print(f'no feasible trial: every one has a case that did not finish ({out}/tuning.md)', file=sys.stderr)
        return 3
    v = report['validation']
    print(f'best      trial {best["trial"]}: {report["objective"]} S_t {best["value"]:.3f} % (default parameters: '
          f'{_pct(report["default"]["value"])} %): {", ".join(f"{k}={v}" for k, v in best["params"].items())}')
    if v is not None:
        print(f'validation on robustness draws of seed {v["seed"]}: S_t min / mean default '
              f'{_pct(v["default"]["S_t_min"])} / {_pct(v["default"]["S_t_mean"])}, tuned '
              f'{_pct(v["tuned"]["S_t_min"])} / {_pct(v["tuned"]["S_t_mean"])}')
    print(f'written   {out}/best.yaml, tuning.md, tuning.json, history.png, params.png '
          f'({time.monotonic() - t0:.0f} s)')
    return 0


def _pct(value: float | None) -> str:
    return '-' if value is None else f'{value:.3f}'


def cmd_campaign(args: argparse.Namespace) -> int:
    """A matrix of cases or a study on the campaign engine, resumable, tabulated."""
    from dataclasses import replace
    from pathlib import Path

    from shake_table_studies.campaign import file_matrix, paper_matrix, progress_printer, run_campaign
    from shake_table_paper.results import TABLES
    study = _study_of(args)
    paper, writer = None, None
    if study is not None:
        from shake_table_studies.studies import study_matrix, study_writer
        items, writer = study_matrix(study), study_writer(study)
    elif len(args.matrix) != 1:
        raise CaseError(f'--matrix {" ".join(args.matrix)}: only "records" takes an argument (the directory)')
    elif args.matrix[0] in TABLES:
        if args.window:
            raise CaseError(f'--window: the paper matrix {args.matrix[0]} runs the paper\'s 0-40 s of Kobe; give the '
                            'window in a campaign file or a study')
        items, paper = paper_matrix(args.matrix[0], args.record), TABLES[args.matrix[0]]
    else:
        items = file_matrix(Path(args.matrix[0]))
        if args.window:
            window = (float(args.window[0]), float(args.window[1]))
            items = [replace(item, case=replace(item.case, window=window)) for item in items]
    if args.actual:
        from shake_table_experiment.case import on_actual_table
        items = [replace(item, case=on_actual_table(item.case)) for item in items]
    if args.runner:
        items = [replace(item, runner=args.runner) for item in items]
    if args.structure_model:
        if study is not None and study.kind == 'robustness':
            raise CaseError('--structure-model: the robustness study perturbs the paper\'s SDOF (k1, c1, yield '
                            'displacement); give the structure of the others in the study file or run them without it')
        from shake_table_experiment.case import with_structure_model
        items = [replace(item, case=with_structure_model(item.case, args.structure_model)) for item in items]
    if args.model:
        from shake_table_studies.sysid import with_model
        items = [replace(item, case=with_model(item.case, args.model)) for item in items]
    if args.table_model:
        items = [replace(item, case=with_table_model(item.case, args.table_model)) for item in items]
    from shake_table_experiment.outputs import OutputLock, refuse_other_kind
    check_output_dir(args.out)
    out = Path(args.out)
    refuse_other_kind(out, 'campaign')
    with OutputLock(out, 'campaign', ' '.join(args.matrix)):   # another command writing there: refused at once
        print(f'campaign  {len(items)} cases on '
              + (f'the cluster of {args.scheduler or args.scheduler_file}' if args.scheduler or args.scheduler_file
                 else f'a local cluster of {args.jobs or _cores()} worker process(es)') + f', into {out}/',
              flush=True)
        rows = run_campaign(items, out, jobs=args.jobs, paper=paper, progress=progress_printer(),
                            scheduler=args.scheduler, scheduler_file=args.scheduler_file, wall_jobs=args.wall_jobs,
                            writer=writer)
    if study is None:
        print((out / 'table.md').read_text(), end='')
        print(f'written   {out}/table.md, table.csv, table.png')
    else:
        print((out / 'summary.md').read_text(), end='')
        figures = ', '.join(sorted(p.name for p in out.glob('*.png')))
        print(f'written   {out}/table.csv, summary.md, summary.json, {figures}')
    failed = [r for r in rows if r['status'] != 'finished']
    for r in failed[:5]:
        print(f"not finished: {r['id']}: {r['status']}: {r.get('error') or r.get('reason') or ''}", file=sys.stderr)
    if len(failed) > 5:
        print(f'not finished: {len(failed) - 5} more (table.csv)', file=sys.stderr)
    return 0 if not failed else 3


def _cores() -> int:
    import os
    return os.cpu_count() or 1


def _study_of(args: argparse.Namespace):
    """The study that ``--matrix`` names (with ``--samples``, ``--seed``, ``--amplitudes``, ``--record``), or
    None for a paper matrix or a campaign file."""
    from dataclasses import replace
    from pathlib import Path

    from shake_table_studies.studies import STUDIES, Study, read_study
    name, rest = args.matrix[0], args.matrix[1:]
    study = None
    if name in STUDIES:
        if name == 'records':
            if len(rest) != 1:
                raise CaseError('--matrix records DIR: give the directory of the records')
            study = Study(kind=name, records=rest[0])
        elif rest:
            raise CaseError(f'--matrix {name} takes no argument, got {" ".join(rest)}')
        else:
            study = Study(kind=name)
    elif name.endswith(('.yaml', '.yml')) and not rest:
        import yaml
        try:
            doc = yaml.safe_load(Path(name).read_text())
        except (OSError, yaml.YAMLError):
            doc = None                   # file_matrix names the error
        if isinstance(doc, dict) and 'study' in doc:
            study = read_study(Path(name))
    if study is None:
        for option in ('samples', 'seed', 'amplitudes'):
            if getattr(args, option) is not None:
                raise CaseError(f'--{option} is for the studies (--matrix robustness, delay-mismatch, records DIR or '
                                'a study file)')
        return None
    changes = {k: getattr(args, k) for k in ('samples', 'seed') if getattr(args, k) is not None}
    if args.amplitudes:
        changes['amplitudes'] = tuple(args.amplitudes)
    if args.record:
        changes['record'] = args.record
    if args.window:
        changes['window'] = (float(args.window[0]), float(args.window[1]))
    study = replace(study, **changes)
    study.validate('--matrix ' + ' '.join(args.matrix))
    return study


def cmd_report(args: argparse.Namespace) -> int:
    """One HTML page and a markdown summary of several runs."""
    from pathlib import Path

    from shake_table_studies.report import write_report
    check_output_dir(args.out)
    html_path, md_path = write_report([Path(d) for d in args.runs], Path(args.out))
    print(md_path.read_text(), end='')
    print(f'written   {html_path}, {md_path}')
    return 0


def _loopback(host: str) -> bool:
    """Whether ``host`` is an address of this machine only (127.0.0.0/8, ::1, localhost)."""
    import ipaddress
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _check_live_port(port: int, host: str = '127.0.0.1') -> None:
    """CaseError (nothing is run) when ``--live PORT`` is out of range, ``--live-host`` is not an address of this
    machine, or another program listens on the port."""
    import socket
    if not 1 <= port <= 65535:
        raise CaseError(f'--live PORT must be in [1, 65535], got {port}')
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)   # as the live view's server binds
        try:
            sock.bind((host, port))
        except socket.gaierror as err:
            raise CaseError(f'--live-host {host}: not an address ({err.strerror})') from None
        except OSError as err:
            if err.errno == errno.EADDRNOTAVAIL:
                raise CaseError(f'--live-host {host}: not an address of this machine ({err.strerror}); give one of '
                                'its interfaces (ip -brief address), or 0.0.0.0 for all') from None
            raise CaseError(f'--live {port}: the port is in use on {host} ({err.strerror}): another program '
                            f'(or a live view still up) listens there; choose another --live PORT') from None


def _foxglove_layout() -> str:
    """The Foxglove layout of the live view, as a path from the current directory where it is below it."""
    from pathlib import Path
    layout = Path(__file__).resolve().parents[1] / 'config' / 'foxglove' / 'nde.json'
    source = Path(os.environ.get('SHAKE_TABLE_ROOT', '')) / 'src' / 'shake_table_bringup' / 'config' / 'foxglove' \
        / 'nde.json'
    if source.is_file():
        layout = source.resolve()     # the source tree's, not the colcon install's copy
    try:
        return str(layout.relative_to(Path.cwd()))
    except ValueError:
        return str(layout)


def cmd_sysid(args: argparse.Namespace) -> int:
    """Identify the table through the graph (paper Section 4.1.1)."""
    from pathlib import Path

    from shake_table_studies.sysid import identify
    check_output_dir(args.out)
    table_model = load_table_model(args.table_model) if args.table_model else None
    r = identify(args.plant, Path(args.out), args.amplitude_mm, tuple(args.band), args.duration, args.order,
                 args.clock, friction=args.friction, table_backend=args.table_backend, target=args.target,
                 structure_model=args.structure_model, table_model=table_model)
    num = ' '.join(f'{v:.4g}' for v in r['numerator'])
    den = ' '.join(f'{v:.4g}' for v in r['denominator'])
    print(f"fitted    G0d(s) = [{num}] / [{den}], delay {r['delay_s'] * 1e3:.2f} ms "
          f"(hold convention), fit error {r['fit_error']:.3f}")
    d = r['derived_parameters']
    if 'natural_frequency_hz' in d:
        print(f"derived   m0 = {d['m0']:g} kg, c0 = {d['c0'] / 1e3:.2f} kN s/m, k0 = {d['k0'] / 1e3:.2f} kN/m, "
              f"{d['natural_frequency_hz']:.2f} Hz, zeta {d['damping_ratio']:.3f}")
    elif 'm1' in d:
        print(f"derived   m0 = {d['m0']:g} kg, c0 = {d['c0'] / 1e3:.2f} kN s/m, k0 = {d['k0'] / 1e3:.2f} kN/m; "
              f"m1 = {d['m1']:.1f} kg, c1 = {d['c1']:.1f} N s/m, k1 = {d['k1'] / 1e3:.2f} kN/m")
    print(f'written   {args.out}/model.yaml, sysid.json, frf.png, run/bag')
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """The NDE graph at 1 kHz (or in lockstep), recorded to DIR/bag, summarised in DIR/summary.json."""
    from shake_table_launch.launch import run_graph
    from shake_table_graph.topics import new_run_id
    from shake_table_graph.registry import external_nodes
    case = case_from(args, args.mode)
    try:
        external = external_nodes(args.external) if args.external is not None else ()
    except ValueError as err:
        raise CaseError(str(err)) from None
    if args.live_host != '127.0.0.1' and args.live is None:
        raise CaseError('--live-host is for a run with --live')
    if args.live is not None:
        _check_live_port(args.live, args.live_host)
    if args.live_decimation != 1 and args.live is None:
        raise CaseError('--live-decimation is for a run with --live')
    if args.live_decimation < 1:
        raise CaseError(f'--live-decimation N must be a whole number >= 1, got {args.live_decimation}')
    run_id = new_run_id()
    out = check_new_run_dir(args.out) if args.out else next_run_dir(run_id)
    line = ProgressLine()

    def progress(step: int, total: int) -> None:
        line(f'  step {step:7d} of {total} ({100.0 * step / total:3.0f} %)')
    if args.live is not None:
        print(f'live      ws://{args.live_host}:{args.live} (Foxglove or Lichtblick: open connection; layout '
              f'{_foxglove_layout()}, docs/live.md)')
        if not _loopback(args.live_host):
            print(f'warning: the live view listens on {args.live_host}:{args.live}, beyond this machine: anyone who '
                  'can reach that address can connect and watch the run (it accepts no command, and it has no '
                  'password or encryption); serve it on the lab network only (docs/network.md)', file=sys.stderr)
    try:
        outcome = run_graph(case, out, clock=args.clock, launch=args.launch, duration=args.duration,
                            progress=progress, table_backend=args.table_backend, target=args.target,
                            live=args.live, run_id=run_id, live_decimation=args.live_decimation,
                            external=external, live_host=args.live_host)
    except BaseException:
        if not args.out:                # the new run directory made for this run, left empty: nothing behind
            with contextlib.suppress(OSError):
                out.rmdir()
        raise
    line.close()
    s = outcome.summary
    print(format_run_summary(s, str(out)))
    if not args.out:
        latest = point_latest(out)
        if latest is not None:
            s.setdefault('warnings', []).append(latest)
    for warning in s.get('warnings', []):
        print(f'warning: {warning}', file=sys.stderr)
    if s.get('status') != 'finished':
        print(f"shake-table run: error: the run {s.get('status')}: {s.get('reason') or 'no reason recorded'}",
              file=sys.stderr)
        return outcome.exit_code
    within = s.get('answered_within_tick')
    if within is not None and within < 0.995:
        hint = ('--clock lockstep' if args.launch == 'grouped' else
                '--launch grouped (the loop in one process, the metrics in another) or --clock lockstep')
        print(f"warning: {100 * (1 - within):.1f} % of the steps had late answers, so the scores include timing "
              f"errors of this machine, not only the controller's; on 2 cores try {hint} "
              f"(docs/performance.md)", file=sys.stderr)
    return 0
