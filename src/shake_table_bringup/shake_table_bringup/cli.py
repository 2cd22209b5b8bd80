"""The ``shake-table`` command.

    shake-table simulate ...    offline numerical simulation of one case (paper Section 3, Table 1)
    shake-table run ...         the NDE ROS 2 graph at 1 kHz, recorded to a rosbag2 bag (paper Section 4.1)

Run ``shake-table <command> --help`` for the options of each.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
from collections.abc import Sequence

from nsbc_controller.errors import ControllerError
from numerical_structure.errors import StructureError
from shake_table_bringup.case import CONTROLLERS, DT, MODE_HELP, MODES, STRUCTURES, Case, on_actual_table
from shake_table_bringup.outputs import check_new_run_dir, check_output_dir, next_run_dir, point_latest
from shake_table_bringup.sysid import MAX_ORDER
from shake_table_bringup.errors import BringupError, CaseError
from table_plant.errors import TablePlantError
from table_plant.loop import EXIT_SIGNAL
from table_plant.models import PAPER_NOISE, SensorNoise

USER_ERRORS = (BringupError, ControllerError, StructureError, TablePlantError)
ACTUAL_HELP = ('the table carrying the steel structure of Section 4.2 (Eq. 17 parameters: m0 250 kg, c0 4.15 kN '
               's/m, k0 69.09 kN/m; m1 200 kg, c1 120 N s/m, k1 43 kN/m)')
#: The exit statuses of ``run`` (and of ``simulate``, ``sysid``, ``campaign`` where they apply).
EXIT_STATUSES = ('exit status: 0 finished; 2 a parameter, file or option error (nothing was run); 3 a limit or a '
                 'non-finite value (the interlock); 4 peers missing at the start, or the ROS domain held by another '
                 'experiment; 5 the watchdog, or a node that was lost, died or hung; 6 SIGINT/SIGTERM; 7 the table '
                 'target broke the protocol or reported a fault; 8 finished, but the bag misses messages '
                 '(status incomplete)')


def _mode_option(p: argparse.ArgumentParser, default: str) -> None:
    p.add_argument('--mode', choices=MODES, default=default,
                   help='; '.join(f'{m}: {MODE_HELP[m]}' for m in MODES) + f' (default {default})')

def _case_options(p: argparse.ArgumentParser) -> None:
    p.add_argument('--record', metavar='FILE',
                   help='ground-motion record: PEER .AT2 (in the units of its header, g) or two-column '
                        'time,acceleration text/CSV (m/s2); default: the built-in seeded synthetic motion (40 s, '
                        'PGA 8.18 m/s2)')
    p.add_argument('--units', choices=('g', 'gal', 'm/s2'),
                   help='units of the record values (default: the .AT2 header\'s, g; m/s2 for text); a warning '
                        'when they contradict the header')
    p.add_argument('--amplitude', type=float, default=1.0, metavar='A',
                   help='scale of the record, in (0, 10]: 1.0 = 100 %% (default 1.0)')
    p.add_argument('--window', type=float, nargs=2, metavar=('T0', 'T1'),
                   help='use only T0..T1 seconds of the record, inside it (default: all of it)')
    p.add_argument('--structure', choices=STRUCTURES, default='nonlinear',
                   help='structure on the table: linear, or the Eq. 11 trilinear spring (default nonlinear)')
    p.add_argument('--controller', choices=CONTROLLERS, default='nsbc',
                   help='ibc (feed-forward only) or nsbc (plus nonlinear-signal feedback) (default nsbc)')
    p.add_argument('--actual', action='store_true', help=ACTUAL_HELP + ' (use it with --mode mounted)')
    p.add_argument('--model', metavar='MODEL.yaml',
                   help='controller linear model identified by shake-table sysid (default: Eq. 13 from the '
                        'known parameters)')
    noise = p.add_mutually_exclusive_group()
    noise.add_argument('--noise-seed', type=int, metavar='N',
                       help=f'seed of the measurement noise (default {PAPER_NOISE.seed}; noise std '
                            f'{PAPER_NOISE.displacement_std * 1e3:g} mm, {PAPER_NOISE.acceleration_std:g} m/s2)')
    noise.add_argument('--no-noise', action='store_true', help='no measurement noise')


def _table_options(p: argparse.ArgumentParser) -> None:
    hw = p.add_argument_group('the table', 'a simulated table (default) or a real-time target over UDP '
                              '(docs/hardware.md)')
    hw.add_argument('--table-backend', choices=('simulated', 'udp'), default='simulated',
                    help='simulated: the table model inside table_plant (default); udp: a real-time target')
    hw.add_argument('--target', default='127.0.0.1:9870', metavar='HOST:PORT',
                    help='address of the target for --table-backend udp (default 127.0.0.1:9870; '
                         '"shake-table target" starts a stand-in there)')


def _safety_options(p: argparse.ArgumentParser, watchdog: bool) -> None:
    """The interlock options (the same in ``simulate`` and ``run``: the same experiment loop checks them)."""
    from table_plant.safety import DEFAULT_LIMITS, SafetySettings
    defaults = ', '.join(f'{n} {lim.bound:g} {lim.unit}' for n, lim in DEFAULT_LIMITS.items())
    safety = p.add_argument_group('interlocks', 'limits with actions, watchdog and the abort ramp '
                                  '(docs/reliability.md); an abort exits with status 3')
    safety.add_argument('--limit', action='append', metavar='NAME=BOUND[:ACTION]',
                        help=f'set a limit and optionally its action (indicate or abort, default abort); '
                             f'repeatable. Defaults: {defaults}')
    safety.add_argument('--ramp-time', type=float, metavar='S',
                        help=f'ramp of the table to neutral after an abort (default {SafetySettings().ramp_time:g} s)')
    if watchdog:
        safety.add_argument('--watchdog-steps', type=int, metavar='N',
                            help=f'consecutive late answers held before the watchdog aborts (wall clock; default '
                                 f'{SafetySettings().watchdog_steps})')
    safety.add_argument('--feedback-gain', type=float, metavar='G',
                        help='scale of the NSBC feedback K_sigma, in [-10, 10] (default 1; a negative gain makes '
                             'the controller unstable, to try the instability interlock)')


def _case_from(args: argparse.Namespace, mode: str) -> Case:
    if args.no_noise:
        noise: SensorNoise | None = None
    elif args.noise_seed is not None:
        noise = SensorNoise(PAPER_NOISE.displacement_std, PAPER_NOISE.acceleration_std, args.noise_seed)
    else:
        noise = PAPER_NOISE
    case = Case(record=args.record, units=args.units, amplitude=args.amplitude,
                window=tuple(args.window) if args.window else None, structure=args.structure,
                controller=args.controller, mode=mode, noise=noise)
    if args.actual:
        case = on_actual_table(case)
    if args.model:
        from shake_table_bringup.sysid import with_model
        case = with_model(case, args.model)
    if getattr(args, 'feedback_gain', None) is not None:
        from dataclasses import replace
        case = replace(case, settings=replace(case.settings, feedback_gain=args.feedback_gain))
    if hasattr(args, 'limit'):
        case = _with_safety(case, args)
    return case


def _with_safety(case: Case, args: argparse.Namespace) -> Case:
    """The case with the interlock options of ``run`` (``--limit``, ``--ramp-time``, ``--watchdog-steps``)."""
    from dataclasses import replace

    from table_plant.safety import ACTIONS, DEFAULT_LIMITS
    safety = case.safety
    for item in args.limit or ():
        name, sep, rest = item.partition('=')
        bound_text, _, action = rest.partition(':')
        if not sep or name not in DEFAULT_LIMITS:
            raise CaseError(f'--limit {item!r}: expected NAME=BOUND[:ACTION] with NAME one of '
                            f'{", ".join(DEFAULT_LIMITS)}')
        try:
            bound = float(bound_text)
        except ValueError:
            raise CaseError(f'--limit {item!r}: BOUND must be a number in {DEFAULT_LIMITS[name].unit}') from None
        if action and action not in ACTIONS:
            raise CaseError(f'--limit {item!r}: ACTION must be one of {", ".join(ACTIONS)}')
        safety = safety.with_limit(name, bound, action or None)
    if args.ramp_time is not None:
        safety = replace(safety, ramp_time=args.ramp_time)
    if getattr(args, 'watchdog_steps', None) is not None:
        safety = replace(safety, watchdog_steps=args.watchdog_steps)
    return replace(case, safety=safety)


def _progress(enabled: bool):
    if not enabled:
        return None

    def report(step: int, total: int) -> None:
        pct = 100.0 * step / total
        print(f'\r  simulating {step / 1000:6.1f} s of {total / 1000:.1f} s ({pct:3.0f} %)', end='',
              file=sys.stderr, flush=True)
    return report


def cmd_simulate(args: argparse.Namespace) -> int:
    """Offline simulation of one case."""
    from shake_table_bringup.preflight import preflight
    from shake_table_bringup.simulation import simulate
    case = _case_from(args, args.mode)
    for warning in preflight(case).warnings:     # run's checks: a case that run would refuse is refused here too
        print(f'warning: {warning}', file=sys.stderr)
    show = not args.json and sys.stderr.isatty()
    result = simulate(case, _progress(show))
    if show:
        print(file=sys.stderr)
    summary = result.summary()
    if args.json:
        print(json.dumps(summary, default=_json_default))
    else:
        print(format_summary(summary))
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
    from metrics.analysis import analyze_bag
    from metrics.errors import BagError
    check_output_dir(args.out)
    try:
        result = analyze_bag(args.bag, args.out)
    except BagError as err:
        raise CaseError(str(err)) from err
    for w in result['warnings']:
        print(f'warning: {w}', file=sys.stderr)
    tr = result['tracking']
    print(f"scores    {format_scores(result)}   "
          f"({result['scored_steps']} steps; online scorer: "
          f"{'same to 1e-6' if abs(result.get('online_minus_bag', {}).get('S_t', 1.0)) < 1e-6 else 'differs'})")
    print(f"tracking  delay {tr['delay_estimate_ms']:.1f} ms, RMS error {tr['normalized_rms_error_pct']:.2f} %, "
          f"peak error {tr['normalized_peak_error_pct']:+.2f} %")
    print(f"written   {args.out}/analysis.json, signals.csv, {', '.join(result['figures'])}")
    return 0


def cmd_campaign(args: argparse.Namespace) -> int:
    """A matrix of cases, resumable and parallel, tabulated beside the paper."""
    from pathlib import Path

    from shake_table_bringup.campaign import file_matrix, paper_matrix, progress_printer, run_campaign
    from shake_table_paper.results import TABLES
    if args.matrix in TABLES:
        items, paper = paper_matrix(args.matrix, args.record), TABLES[args.matrix]
    else:
        items, paper = file_matrix(Path(args.matrix)), None
    from dataclasses import replace
    if args.actual:
        items = [replace(item, case=on_actual_table(item.case)) for item in items]
    if args.runner:
        items = [replace(item, runner=args.runner) for item in items]
    if args.model:
        from shake_table_bringup.sysid import with_model
        items = [replace(item, case=with_model(item.case, args.model)) for item in items]
    check_output_dir(args.out)
    rows = run_campaign(items, Path(args.out), jobs=args.jobs, paper=paper, progress=progress_printer())
    print((Path(args.out) / 'table.md').read_text(), end='')
    print(f'written   {args.out}/table.md, table.csv, table.png')
    return 0 if all(r['status'] == 'finished' for r in rows) else 3


def cmd_report(args: argparse.Namespace) -> int:
    """One HTML page and a markdown summary of several runs."""
    from pathlib import Path

    from shake_table_bringup.report import write_report
    check_output_dir(args.out)
    html_path, md_path = write_report([Path(d) for d in args.runs], Path(args.out))
    print(md_path.read_text(), end='')
    print(f'written   {html_path}, {md_path}')
    return 0


def cmd_sysid(args: argparse.Namespace) -> int:
    """Identify the table through the graph (paper Section 4.1.1)."""
    from pathlib import Path

    from shake_table_bringup.sysid import identify
    check_output_dir(args.out)
    r = identify(args.plant, Path(args.out), args.amplitude_mm, tuple(args.band), args.duration, args.order,
                 args.clock, friction=args.friction, table_backend=args.table_backend, target=args.target)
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
    from shake_table_bringup.launch import run_graph
    case = _case_from(args, args.mode)
    out = check_new_run_dir(args.out) if args.out else next_run_dir()
    show = sys.stderr.isatty()

    def progress(step: int, total: int) -> None:
        end = '\r' if show else '\n'
        print(f'  step {step:7d} of {total} ({100.0 * step / total:3.0f} %)', end=end, file=sys.stderr,
              flush=True)
    outcome = run_graph(case, out, clock=args.clock, launch=args.launch, duration=args.duration,
                        progress=progress, table_backend=args.table_backend, target=args.target)
    if show:
        print(file=sys.stderr)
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


def format_scores(s: dict) -> str:
    """``S_f = 99.87 %   S_t = 99.52 %``, or why a score is not defined."""
    def one(name: str) -> str:
        v = s.get(name)
        if isinstance(v, (int, float)) and math.isfinite(v):
            return f'{name} = {v:.2f} %'
        if s.get('score_error'):
            why = s['score_error']
        elif not s.get('steps'):
            why = 'no step ran'
        elif name == 'S_f' and isinstance(s.get('S_t'), (int, float)):
            why = 'steps are missing, and a spectrum needs every one'
        else:
            why = 'no reference to score against'
        return f'{name} not defined ({why})'
    return f"{one('S_f')}   {one('S_t')}"


def _case_line(st: dict) -> str:
    mode = st['mode']
    return (f"case      {mode} ({MODE_HELP.get(mode, '')}): {st['structure']} structure, "
            f"{st['controller'].upper()}, amplitude {100 * st['amplitude']:g} %, record {st['record']}")


def format_run_summary(s: dict, out: str) -> str:
    """Readable summary of a graph run."""
    st = s['settings']
    fmt = (lambda v, spec: format(v, spec) if isinstance(v, (int, float)) else 'n/a')
    lines = [
        f"{_case_line(st)} ({s['clock']} clock, {s['launch']})",
        f"scores    {format_scores(s)}   ({s.get('steps')} steps, {(s.get('steps') or 0) * DT:g} s)",
        f"timing    rate {fmt(s.get('mean_rate_hz'), '.2f')} Hz, period p50 {fmt(s.get('period_p50_ms'), '.3f')} ms"
        f" p99 {fmt(s.get('period_p99_ms'), '.3f')} ms, late steps {s.get('late_steps')}, "
        f"lost messages {s.get('lost_messages')}",
        f"status    {s.get('status')}{(': ' + s['reason']) if s.get('reason') else ''}; exit codes "
        f"{s.get('exit_codes')}",
        f"written   {out}/summary.json" + (f" (no bag: {s['bag_removed']})" if s.get('bag_removed')
                                             else f", {out}/bag"),
    ]
    return '\n'.join(lines)


def _json_default(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if hasattr(obj, 'tolist'):
        return obj.tolist()
    return str(obj)


def format_summary(s: dict) -> str:
    """Readable summary of a run."""
    st = s['settings']
    lines = [
        _case_line(st),
        f"scores    {format_scores(s)}   ({s['steps']} steps, {s['duration_s']:.1f} s)",
        f"peaks     table {s['peak_table_displacement'] * 1e3:.1f} mm, command {s['peak_command'] * 1e3:.1f} mm, "
        f"drift {s['peak_drift'] * 1e3:.1f} mm, reference {s['peak_reference_acceleration']:.2f} m/s2",
        f"status    {s['status']}{(': ' + s['reason']) if s['reason'] else ''}",
    ]
    if s.get('wall_time_s'):
        lines.append(f"speed     {s['wall_time_s']:.2f} s wall, {s['real_time_factor']:.0f}x real time")
    return '\n'.join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the shake-table command."""
    parser = argparse.ArgumentParser(
        prog='shake-table', epilog=EXIT_STATUSES,
        description='Numerically disturbed shake table experiments (Enokida, Ikago & Kajiwara 2022): offline '
                    'simulation, the ROS 2 NDE graph at 1 kHz, and analysis.')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    p = sub.add_parser('simulate', help='offline numerical simulation of one case (Table 1)',
                       description='Simulate table + structure + controller offline (paper Section 3) through the '
                                   'experiment loop of the graph (the same interlocks) and print S_t and S_f '
                                   '(Eq. 12). Example (Table 1, 80 % nonlinear NSBC): shake-table simulate '
                                   '--record KJM000.AT2 --amplitude 0.8 --window 0 40',
                       epilog='exit status: 0 finished; 2 a parameter, file or option error; 3 an interlock '
                              '(limit, stroke)')
    _case_options(p)
    _mode_option(p, 'mounted')
    p.add_argument('--json', action='store_true', help='print exactly one JSON object on stdout')
    _safety_options(p, watchdog=False)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser('run', help='the NDE graph at 1 kHz, recorded to a rosbag2 bag (Table 2)',
                       description='Start the ROS 2 graph (table_plant, numerical_structure, nsbc_controller, '
                                   'scorer, recorder), run the case, write OUT/bag and OUT/summary.json. With no '
                                   'options: built-in motion, nonlinear structure, NSBC, NDE, wall clock, and a new '
                                   'directory runs/<date>-<time> (runs/latest points at the newest).',
                       epilog=EXIT_STATUSES)
    _case_options(p)
    _mode_option(p, 'nde')
    p.add_argument('--clock', choices=('wall', 'lockstep'), default='wall',
                   help='wall: 1 kHz wall timer (default); lockstep: deterministic, as fast as the graph answers')
    p.add_argument('--launch', choices=('processes', 'composed', 'grouped'), default='grouped',
                   help='grouped (default): the 1 kHz loop (plant, controller, structure) in one process and '
                        'recorder + scorer in another; processes: one process per node (on 2 cores its stalls '
                        'trip the 10 ms answer watchdog within a minute; give --watchdog-steps 200); composed: all '
                        'nodes in one process')
    p.add_argument('--duration', type=float, metavar='S',
                   help='run only the first S seconds of the reference, S > 0 (default: all of it)')
    p.add_argument('--out', metavar='DIR',
                   help='output directory, which must not hold a run (default: a new runs/<date>-<time>, and '
                        'runs/latest pointing at it)')
    _safety_options(p, watchdog=True)
    _table_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser('target', help='the stand-in real-time target: the simulated table behind UDP',
                       description='Serve the simulated table (paper Eq. 16, the paper\'s noise) behind the UDP '
                                   'protocol of docs/hardware.md, for --table-backend udp. Run it in another '
                                   'terminal: shake-table target, then shake-table run --table-backend udp.',
                       add_help=False)
    p.set_defaults(func=cmd_target)

    p = sub.add_parser('recover', help='rebuild the bag of a recorder that was killed',
                       description='Read the complete MCAP chunks of a bag whose recorder died before finalising '
                                   'it (SIGKILL, power loss) and write a finalised bag in its place; the original '
                                   'directory is kept as BAG_DIR.killed. shake-table run does this by itself.')
    p.add_argument('bag', metavar='BAG_DIR', help='the bag directory to recover (e.g. runs/x/bag)')
    p.set_defaults(func=cmd_recover)

    p = sub.add_parser('analyze', help='analyse a run from its bag: scores, CSV and figures',
                       description='Read BAG_DIR with rosbags (no ROS needed), recompute S_t and S_f, and write '
                                   'OUT/analysis.json, OUT/signals.csv and PNG figures (acceleration, spectra, '
                                   'hysteresis, command parts, nonlinear signal, loop timing).')
    p.add_argument('bag', metavar='BAG_DIR', help='the bag directory of a run (e.g. runs/latest/bag)')
    p.add_argument('--out', required=True, metavar='DIR',
                   help='output directory (created; files of the same names in it are replaced)')
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser('sysid', help='identify the table with band-limited white noise (Eq. 16, 17)',
                       description='Play seeded band-limited white noise through the graph, estimate the '
                                   'displacement/command frequency response (H1) from the bag, fit a rational '
                                   'transfer function plus delay; write OUT/model.yaml (for --model), '
                                   'sysid.json and frf.png.')
    p.add_argument('--plant', choices=('bare', 'mounted'), default='bare',
                   help='bare: the bare table (Eq. 16); mounted: the table carrying the steel structure (Eq. 17) '
                        '(default bare)')
    p.add_argument('--amplitude-mm', type=float, default=15.0, metavar='MM',
                   help='maximum excitation, in (0, 200] mm (default 15)')
    p.add_argument('--band', type=float, nargs=2, default=(0.1, 50.0), metavar=('LO', 'HI'),
                   help='excitation and fit band [Hz] (default 0.1 50)')
    p.add_argument('--duration', type=float, default=180.0, metavar='S', help='excitation length [s] (default 180)')
    p.add_argument('--order', type=int, metavar='N', help=f'denominator order of the fit, in [1, {MAX_ORDER}] '
                                                          '(default 2 bare, 4 mounted)')
    p.add_argument('--clock', choices=('lockstep', 'wall'), default='lockstep',
                   help='lockstep: deterministic, as fast as the graph answers (default); wall: the 1 kHz wall '
                        'clock, as on a real table')
    p.add_argument('--friction', type=float, default=0.0, metavar='N',
                   help='Coulomb friction on the simulated table [N] (default 0: a linear table)')
    p.add_argument('--out', required=True, metavar='DIR',
                   help='output directory: model.yaml, sysid.json, frf.png and the run (DIR/run)')
    _table_options(p)
    p.set_defaults(func=cmd_sysid)

    p = sub.add_parser('campaign', help='run a matrix of cases and tabulate them beside the paper',
                       description='Run the cases of paper Table 1, 2 or 3 (or of a YAML file: see '
                                   'shake_table_bringup/campaign.py), resumable (finished cases are kept) and in '
                                   'parallel; write OUT/table.md, table.csv and table.png.',
                       epilog='exit status: 0 every case finished; 2 an option or file error; 3 a case did not '
                              'finish')
    p.add_argument('--matrix', required=True, metavar='table1|table2|table3|FILE.yaml',
                   help='table1: the offline simulation (9 cases); table2: the NDE graph on the wall clock (9 '
                        'cases, ~7 min); table3: the table carrying the steel structure (3 cases); or a campaign '
                        'YAML file')
    p.add_argument('--out', required=True, metavar='DIR',
                   help='campaign directory: DIR/cases/<case>/ and the tables; an existing one is resumed')
    p.add_argument('--jobs', type=int, default=1, metavar='N', help='cases run in parallel (default 1)')
    p.add_argument('--runner', choices=('simulate', 'lockstep', 'wall'),
                   help='override how every case runs: simulate (offline), lockstep (the graph, deterministic), '
                        'wall (the graph at 1 kHz) (default: each case\'s own, as the matrix says)')
    p.add_argument('--record', metavar='FILE', help='JMA Kobe NS record for the paper matrices (default: '
                                                    '../shared/data/records/kobe_jma_1995/RSN1106_KOBE_KJM000.AT2)')
    p.add_argument('--actual', action='store_true', help='every case on ' + ACTUAL_HELP + ' (table3 is on it '
                                                         'already)')
    p.add_argument('--model', metavar='MODEL.yaml', help='controller model of every case (from shake-table sysid)')
    p.set_defaults(func=cmd_campaign)

    p = sub.add_parser('report', help='compare runs side by side (HTML and markdown)',
                       description='One self-contained HTML page (figures embedded) and a markdown summary of '
                                   'the runs, with the paper\'s values where a run is one of the paper\'s cases.')
    p.add_argument('runs', nargs='+', metavar='RUN_DIR', help='--out directories of shake-table run')
    p.add_argument('--out', required=True, metavar='DIR', help='output directory: report.html and report.md')
    p.set_defaults(func=cmd_report)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ['target']:                 # the target parses its own options
        args = argparse.Namespace(command='target', func=cmd_target, target_args=argv[1:])
    else:
        args = parser.parse_args(argv)
    # SIGTERM like SIGINT: before a run's own handling takes over (and after it), a signal ends the command with
    # exit status 6 and one line, never a traceback.
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return int(args.func(args))
    except USER_ERRORS as err:
        print(f'shake-table {args.command}: error: {err}', file=sys.stderr)
        return getattr(err, 'exit_code', 2)
    except OSError as err:          # the file system said no (a full disk, a permission): one line, not a traceback
        where = f': {err.filename}' if err.filename else ''
        print(f'shake-table {args.command}: error: {err.strerror or err}{where}', file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:
        name = err.args[0] if err.args else 'SIGINT'
        what = 'before the run started: nothing was run' if args.command == 'run' else 'stopped'
        print(f'shake-table {args.command}: {name} received {what}', file=sys.stderr)
        return EXIT_SIGNAL
    finally:
        signal.signal(signal.SIGTERM, previous)


def _terminate(signum: int, _frame) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


if __name__ == '__main__':
    sys.exit(main())
