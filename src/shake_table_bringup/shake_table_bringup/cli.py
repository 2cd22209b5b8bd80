"""The ``shake-table`` command: its parser and entry point.

    shake-table simulate ...    offline numerical simulation of one case (paper Section 3, Table 1)
    shake-table run ...         the NDE ROS 2 graph at 1 kHz, recorded to a rosbag2 bag (paper Section 4.1)

Run ``shake-table <command> --help`` for the options of each. This module imports only what the parser needs
(no numpy, scipy or rclpy), so ``--help`` answers at once; the handlers are in
:mod:`~shake_table_bringup.commands`.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence

from ground_motion.defaults import WINDOW_TAPER_S
from ground_motion.errors import GroundMotionError
from nsbc_controller.errors import ControllerError
from nsbc_controller.settings import CONTROLLERS
from numerical_structure.errors import StructureError
from shake_table_experiment.choices import MAX_ORDER, MODE_HELP, MODES, STRUCTURES
from shake_table_experiment.errors import ExperimentError
from table_plant.errors import TablePlantError
from table_plant.noise import PAPER_NOISE

USER_ERRORS = (ExperimentError, GroundMotionError, ControllerError, StructureError, TablePlantError)
STRUCTURE_MODEL_HELP = ('your own structure instead of --structure (docs/structures.md): a .yaml of a built-in kind '
                        '(sdof: the paper\'s SDOF; shear_building: n storeys) or an OpenSeesPy .py defining '
                        'build_model(ops); the numerical structure in --mode nde, carried by the table in --mode '
                        'mounted. The controller\'s Eq. 13 model is the table carrying its first mode unless --model '
                        'is given. Examples: examples/structures/')
ACTUAL_HELP = ('the table carrying the steel structure of Section 4.2 (Eq. 17 parameters: m0 250 kg, c0 4.15 kN '
               's/m, k0 69.09 kN/m; m1 200 kg, c1 120 N s/m, k1 43 kN/m)')
#: The exit statuses of ``run`` (and of ``simulate``, ``sysid``, ``campaign`` where they apply).
EXIT_STATUSES = ('exit status: 0 finished; 2 a parameter, file or option error (nothing was run); 3 a limit or a '
                 'non-finite value (the interlock); 4 peers missing at the start, or the ROS domain held by another '
                 'experiment; 5 the watchdog, or a node that was lost, died or hung; 6 SIGINT/SIGTERM; 7 the table '
                 'target broke the protocol or reported a fault; 8 finished, but the bag misses messages '
                 '(status incomplete)')


def _mode_option(p: argparse.ArgumentParser, default: str) -> None:
    # No argparse default: ``--case`` refuses a --mode given beside it (commands.case_from applies the default).
    p.add_argument('--mode', choices=MODES, help='; '.join(f'{m}: {MODE_HELP[m]}' for m in MODES)
                   + f' (default {default})')
    p.set_defaults(default_mode=default)

def _case_options(p: argparse.ArgumentParser) -> None:
    p.add_argument('--case', metavar='CASE.json',
                   help='run exactly the case of a case file (a campaign writes one per case: '
                        'OUT/cases/<id>/case.json); the case options below (and --mode) are then not allowed')
    first = len(p._actions)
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
                   help='use only T0..T1 seconds of the record, inside it (default: all of it); where the window '
                        'cuts into the record, it is tapered and brought in from rest and out to rest over '
                        '--window-taper seconds, and cut from the whole record with its baseline removed, as an '
                        'operator would (docs/reproduction.md)')
    p.add_argument('--window-taper', type=float, default=WINDOW_TAPER_S, metavar='S',
                   help=f'length of a window\'s taper and of its zones to and from rest, in [0, 10] s (default '
                        f'{WINDOW_TAPER_S:g}; 0 = the plain cut, which can drive the table farther than the whole '
                        'record does)')
    p.add_argument('--structure', choices=STRUCTURES, default='nonlinear',
                   help='the paper\'s SDOF on the table: linear, or the Eq. 11 trilinear spring (default nonlinear)')
    _structure_model_option(p)
    p.add_argument('--controller', default='nsbc', metavar='NAME|FILE.py',
                   help=f'the table controller: {" or ".join(CONTROLLERS)} (built in: the feed-forward alone, or '
                        'with the nonlinear-signal feedback), the name of a controller an installed package '
                        'registers (entry-point group shake_table.controllers), a .py file defining '
                        'make_controller(context), or external (run: no controller node is started; a node of '
                        'yours answers, docs/controllers.md) (default nsbc)')
    _controller_param_options(p)
    p.add_argument('--actual', action='store_true', help=ACTUAL_HELP + ' (use it with --mode mounted)')
    p.add_argument('--model', metavar='MODEL.yaml',
                   help='controller linear model identified by shake-table sysid (default: Eq. 13 from the '
                        'known parameters)')
    _table_model_option(p)
    noise = p.add_mutually_exclusive_group()
    noise.add_argument('--noise-seed', type=int, metavar='N',
                       help=f'seed of the measurement noise (default {PAPER_NOISE.seed}; noise std '
                            f'{PAPER_NOISE.displacement_std * 1e3:g} mm, {PAPER_NOISE.acceleration_std:g} m/s2)')
    noise.add_argument('--no-noise', action='store_true', help='no measurement noise')
    # what --case replaces: each option and its default (commands._case_file refuses one that was given)
    p.set_defaults(case_option_defaults={a.dest: (a.option_strings[-1], a.default) for a in p._actions[first:]})


TABLE_MODEL_HELP = ('a physical table (YAML, docs/fidelity.md; examples/tables/paper_electrodynamic.yaml): the '
                    'electrodynamic actuator, guide friction, the sensors and the table\'s vibration, each '
                    'switchable, instead of the equivalent loop of Eq. 16; its sensors replace the added noise. '
                    'The controller keeps its model')


def _table_model_option(p: argparse.ArgumentParser) -> None:
    # the noise options are named only where they are (simulate, run; not sysid, campaign, benchmark)
    noise = any('--no-noise' in a.option_strings for a in p._actions)
    p.add_argument('--table-model', metavar='FILE.yaml', help=TABLE_MODEL_HELP.replace(
        'the added noise.', 'the added noise (--noise-seed seeds them, --no-noise silences them).') if noise
        else TABLE_MODEL_HELP)


def _structure_model_option(p: argparse.ArgumentParser) -> None:
    p.add_argument('--structure-model', metavar='FILE',
                   help=STRUCTURE_MODEL_HELP)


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
    from nsbc_controller.settings import ControllerSettings
    from shake_table_graph.schema import described
    from table_plant.safety import DEFAULT_LIMITS, SafetySettings
    ramp, ramp_info = described(SafetySettings, 'ramp_time')
    watchdog_default, _ = described(SafetySettings, 'watchdog_steps')
    gain, gain_info = described(ControllerSettings, 'feedback_gain')
    defaults = ', '.join(f'{n} {lim.bound:g} {lim.unit}' for n, lim in DEFAULT_LIMITS.items())
    safety = p.add_argument_group('interlocks', 'limits with actions, watchdog and the abort ramp '
                                  '(docs/reliability.md); an abort exits with status 3')
    safety.add_argument('--limit', action='append', metavar='NAME=BOUND[:ACTION]',
                        help=f'set a limit and optionally its action (indicate or abort, default abort); '
                             f'repeatable. Defaults: {defaults}. diagnostic.NAME=BOUND limits a diagnostic NAME '
                             'the controller reports (in its units; docs/controllers.md)')
    safety.add_argument('--ramp-time', type=float, metavar='S',
                        help=f'ramp of the table to neutral after an abort, in [{ramp_info.low:g}, '
                             f'{ramp_info.high:g}] s (default {ramp:g} s)')
    if watchdog:
        safety.add_argument('--watchdog-steps', type=int, metavar='N',
                            help=f'consecutive late answers held before the watchdog aborts (wall clock; default '
                                 f'{watchdog_default})')
    safety.add_argument('--feedback-gain', type=float, metavar='G',
                        help=f'scale of the NSBC feedback K_sigma, in [{gain_info.low:g}, {gain_info.high:g}] '
                             f'(default {gain:g}; a negative gain makes the controller unstable, to try the '
                             'instability interlock)')


def _duration_option(p: argparse.ArgumentParser) -> None:
    p.add_argument('--duration', type=float, metavar='S',
                   help='run only the first S seconds of the reference, S > 0 (default: all of it)')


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
    _duration_option(p)
    p.add_argument('--json', action='store_true', help='print exactly one JSON object on stdout')
    _safety_options(p, watchdog=False)
    p.set_defaults(handler='cmd_simulate')

    p = sub.add_parser('run', help='the NDE graph at 1 kHz, recorded to a rosbag2 bag (Table 2)',
                       description='Start the ROS 2 graph (table_plant, numerical_structure, nsbc_controller, '
                                   'scorer, recorder), run the case, write OUT/bag and OUT/summary.json. With no '
                                   'options: built-in motion, nonlinear structure, NSBC, NDE, wall clock, and a new '
                                   'directory runs/<run id> (runs/latest points at the newest).',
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
    _duration_option(p)
    p.add_argument('--out', metavar='DIR',
                   help='output directory, which must not hold a run or a campaign (default: a new '
                        'runs/<run id>, <date>-<time>-<suffix>, and runs/latest pointing at it)')
    p.add_argument('--live', type=int, nargs='?', const=8765, metavar='PORT',
                   help='serve the run live to Foxglove or Lichtblick ("open connection", ws://HOST:PORT; '
                        'docs/live.md) from the metrics process, never the loop\'s (default port 8765)')
    p.add_argument('--live-decimation', type=int, default=1, metavar='N',
                   help='with --live: serve every N-th step of the per-step topics, N >= 1, for a slow link '
                        '(default 1: every step; the running scores use every step whatever N)')
    p.add_argument('--live-host', default='127.0.0.1', metavar='ADDR',
                   help='with --live: the address the live view listens on (default 127.0.0.1: this machine '
                        'only); an address of a network interface, or 0.0.0.0 for all, opens it to that network, '
                        'with a warning (docs/network.md)')
    p.add_argument('--external', metavar='NODE[,NODE]',
                   help='nodes you start yourself, here or on another machine of the ROS domain: '
                        'numerical_structure (structure), nsbc_controller (controller); the run prints the command '
                        'for each (scripts/run-node ... --params-file OUT/params.yaml) and waits up to 120 s for '
                        'them (docs/network.md)')
    _safety_options(p, watchdog=True)
    _table_options(p)
    p.set_defaults(handler='cmd_run')

    p = sub.add_parser('target', help='the stand-in real-time target: the simulated table behind UDP',
                       description='Serve the simulated table (paper Eq. 16, the paper\'s noise) behind the UDP '
                                   'protocol of docs/hardware.md, for --table-backend udp. Run it in another '
                                   'terminal: shake-table target, then shake-table run --table-backend udp.',
                       add_help=False)
    p.set_defaults(handler='cmd_target')

    p = sub.add_parser('recover', help='rebuild the bag of a recorder that was killed',
                       description='Read the complete MCAP chunks of a bag whose recorder died before finalising '
                                   'it (SIGKILL, power loss) and write a finalised bag in its place; the original '
                                   'directory is kept as BAG_DIR.killed. shake-table run does this by itself.')
    p.add_argument('bag', metavar='BAG_DIR', help='the bag directory to recover (e.g. runs/x/bag)')
    p.set_defaults(handler='cmd_recover')

    p = sub.add_parser('analyze', help='analyse a run from its bag: scores, CSV and figures',
                       description='Read a run\'s bag with rosbags (no ROS needed), recompute S_t and S_f, and '
                                   'write OUT/analysis.json, OUT/signals.csv and PNG figures (acceleration, '
                                   'spectra, hysteresis, command parts, nonlinear signal, loop timing).')
    p.add_argument('bag', metavar='RUN_DIR|BAG_DIR',
                   help='a run directory (e.g. runs/latest: its bag/ is read) or the bag directory itself')
    p.add_argument('--out', metavar='DIR',
                   help='output directory (created; files of the same names in it are replaced; default: '
                        'RUN_DIR/analysis, beside the bag)')
    p.set_defaults(handler='cmd_analyze')

    p = sub.add_parser('sysid', help='identify the table with band-limited white noise (Eq. 16, 17)',
                       description='Play seeded band-limited white noise through the graph, estimate the '
                                   'displacement/command frequency response (H1) from the bag, fit a rational '
                                   'transfer function plus delay; write OUT/model.yaml (for --model), '
                                   'sysid.json and frf.png.')
    p.add_argument('--plant', choices=('bare', 'mounted'), default='bare',
                   help='bare: the bare table (Eq. 16); mounted: the table carrying the steel structure (Eq. 17) '
                        '(default bare)')
    p.add_argument('--structure-model', metavar='FILE',
                   help='identify the table disturbed by this structure in an NDE (.yaml or OpenSeesPy .py, '
                        'docs/structures.md): the model for --model of runs with the same --structure-model '
                        '(default order 4: the table and the structure\'s first mode)')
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
    _table_model_option(p)
    p.add_argument('--out', required=True, metavar='DIR',
                   help='output directory: model.yaml, sysid.json, frf.png and the run (DIR/run)')
    _table_options(p)
    p.set_defaults(handler='cmd_sysid')

    p = sub.add_parser('campaign', help='run a matrix of cases or a study, on a local Dask cluster or a scheduler',
                       description='Run the cases of paper Table 1, 2 or 3, a study (robustness, delay mismatch, '
                                   'records) or a campaign YAML file as tasks on dask.distributed: a local cluster '
                                   'of worker processes by default, or a running "dask scheduler" '
                                   '(docs/studies.md). Resumable: finished cases are kept, failed ones run again. '
                                   'Writes OUT/table.csv (every case, with its parameters) and OUT/cases/<id>/ '
                                   '(result.json; case.json, which "simulate --case" reruns alone); the paper '
                                   'matrices also table.md and table.png, the studies summary.md/.json and figures.',
                       epilog='exit status: 0 every case finished; 2 an option or file error; 3 a case did not '
                              'finish (failed, aborted or incomplete: see table.csv)')
    p.add_argument('--matrix', required=True, nargs='+', metavar='NAME',
                   help='table1: the offline simulation (9 cases); table2: the NDE graph on the wall clock (9 '
                        'cases, ~7 min); table3: the table carrying the steel structure (3 cases); robustness: '
                        'perturbed plants, IBC and NSBC on the same seeded draws; delay-mismatch: the model delay '
                        'swept against the table\'s; "records DIR": every record of DIR; a study YAML file '
                        '("study: robustness" ...); or a campaign YAML file (shake_table_studies/campaign.py)')
    p.add_argument('--out', required=True, metavar='DIR',
                   help='campaign directory: DIR/cases/<case>/ and the tables; an existing one is resumed')
    study = p.add_argument_group('studies', 'override the study\'s settings (shake_table_studies/studies.py)')
    study.add_argument('--samples', type=int, metavar='N', help='robustness: perturbed plants drawn (default 100)')
    study.add_argument('--seed', type=int, metavar='S',
                       help='robustness: seed of the draws; the same seed gives the same draws on any cluster '
                            '(default 1)')
    study.add_argument('--amplitudes', type=float, nargs='+', metavar='A',
                       help='records: the amplitudes of every record (default 0.5 0.8)')
    study.add_argument('--window', type=float, nargs=2, metavar=('T0', 'T1'),
                       help='the part of each record that runs [s], for a study or every case of a campaign file '
                            '(default: the study\'s - 0-40 s of Kobe; the whole of each record for records - or '
                            'each case\'s own); the paper matrices run their 0-40 s and refuse it')
    _engine_options(p)
    p.add_argument('--runner', choices=('simulate', 'lockstep', 'wall'),
                   help='override how every case runs: simulate (offline), lockstep (the graph, deterministic), '
                        'wall (the graph at 1 kHz) (default: each case\'s own, as the matrix says)')
    p.add_argument('--record', metavar='FILE', help='JMA Kobe NS record for the paper matrices and studies (default: '
                                                    '../shared/data/records/kobe_jma_1995/RSN1106_KOBE_KJM000.AT2)')
    p.add_argument('--actual', action='store_true', help='every case on ' + ACTUAL_HELP + ' (table3 is on it '
                                                         'already)')
    p.add_argument('--model', metavar='MODEL.yaml', help='controller model of every case (from shake-table sysid)')
    _structure_model_option(p)
    p.add_argument('--table-model', metavar='FILE.yaml', help='every case on ' + TABLE_MODEL_HELP)
    p.set_defaults(handler='cmd_campaign')

    p = sub.add_parser('benchmark', help='examine table controllers side by side: IBC, NSBC and yours',
                       description='The standard examination of table controllers, on the campaign engine '
                                   '(Dask, resumable): IBC and NSBC beside every --controller, on the paper\'s '
                                   'Table 2 grid in NDE form (JMA Kobe NS 50/80/100 %, linear and nonlinear), '
                                   'the robustness draws (--samples, seeded: the same draws for every controller), '
                                   'a model-delay sweep and the yielding 3-storey building (shear3.yaml). Writes '
                                   'OUT/scorecard.md, scorecard.json, scorecard.png and OUT/cases/<id>/ '
                                   '(docs/controllers.md).',
                       epilog='exit status: 0 every case finished; 2 an option or file error; 3 a case did not '
                              'finish (an interlock trip, a failed controller: see scorecard.md)')
    p.add_argument('--controller', action='append', default=[], metavar='NAME|FILE.py',
                   help='a controller to examine beside IBC and NSBC (repeatable): an installed name or a .py file '
                        'defining make_controller(context)')
    p.add_argument('--samples', type=int, default=50, metavar='N',
                   help='robustness draws per controller (default 50)')
    p.add_argument('--seed', type=int, default=1, metavar='S', help='seed of the robustness draws (default 1)')
    p.add_argument('--groups', nargs='+', metavar='GROUP', default=['table2', 'robustness', 'delay', 'shear3'],
                   help='the groups to run: table2 robustness delay shear3 (default all)')
    p.add_argument('--record', metavar='FILE', help='JMA Kobe NS record (default: '
                                                    '../shared/data/records/kobe_jma_1995/RSN1106_KOBE_KJM000.AT2)')
    p.add_argument('--runner', choices=('simulate', 'lockstep', 'wall'), default='simulate',
                   help='how every case runs: simulate (offline, default), lockstep (the 1 kHz graph, '
                        'deterministic: a graph run per case) or wall (the '
                        'graph at 1 kHz, the record\'s own length per case; --wall-jobs at a time)')
    p.add_argument('--out', required=True, metavar='DIR',
                   help='benchmark directory: DIR/cases/<case>/ and the scorecard; an existing one is resumed')
    _controller_param_options(p, ' (each --controller of the contract gets them; IBC and NSBC run as they are)')
    p.add_argument('--table-model', metavar='FILE.yaml', help='every case on ' + TABLE_MODEL_HELP)
    _engine_options(p)
    p.set_defaults(handler='cmd_benchmark')

    p = sub.add_parser('tune', help='search a controller\'s parameters over the benchmark\'s cases (Optuna)',
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description='Search the parameters of a controller of the contract (its context.params) '
                                   'with Optuna\'s TPE sampler: each trial runs the benchmark\'s cases of --groups '
                                   'on the campaign engine (offline, Dask) and scores S_t over them, the worst or '
                                   'the mean. The study is kept in OUT/study.db (SQLite): --trials is its total, '
                                   'the same command with a larger N adds trials, and Ctrl-C keeps the finished '
                                   'ones. A trial in which a case does not finish is infeasible, never the best. '
                                   'Writes OUT/best.yaml (a --controller-params file), tuning.md, tuning.json, '
                                   'history.png, params.png, with the default and the best parameters validated '
                                   'on robustness draws of seed --seed + 1 (docs/tuning.md).',
                       epilog='space forms (--space):\n'
                              '  NAME=LOW:HIGH           a float, uniform\n'
                              '  NAME=LOW:HIGH:log       a float, log-uniform (LOW > 0)\n'
                              '  NAME=LOW:HIGH:int       an integer\n'
                              '  NAME=LOW:HIGH:int:log   an integer, log-uniform (LOW >= 1)\n'
                              '  NAME=A|B|C              one of the values (YAML scalars)\n'
                              'example:\n'
                              '  shake-table tune --controller examples/controllers/tvc.py --space kp=0.5:8:log \\\n'
                              '      --space ka=0:0.5 --space kv_scale=0.8:1.2 --trials 40 --out runs/tune-tvc\n'
                              'exit status: 0 done; 2 an option or file error (a changed space: another --out); '
                              '3 no feasible trial; 6 interrupted (the finished trials are kept)')
    p.add_argument('--controller', required=True, metavar='NAME|FILE.py',
                   help='the controller of the contract to tune: a .py file defining make_controller(context) or '
                        'an installed name')
    p.add_argument('--space', action='append', default=[], metavar='NAME=LOW:HIGH[:log]',
                   help='a searched parameter and its range (repeatable; forms below)')
    p.add_argument('--trials', type=int, required=True, metavar='N',
                   help='trials of the study in all (a resumed study adds the missing ones)')
    p.add_argument('--out', required=True, metavar='DIR',
                   help='study directory: study.db and the outputs; an existing study is resumed')
    p.add_argument('--objective', choices=('worst', 'mean'), default='worst',
                   help='S_t over the cases: the worst case (default) or the mean')
    p.add_argument('--groups', nargs='+', metavar='GROUP', default=['table2', 'robustness'],
                   help='the benchmark\'s groups scored: table2 robustness delay shear3 (default table2 robustness)')
    p.add_argument('--samples', type=int, default=10, metavar='N', help='robustness draws (default 10)')
    p.add_argument('--seed', type=int, default=1, metavar='S',
                   help='seed of the robustness draws and of the sampler (default 1; validation: S + 1)')
    p.add_argument('--record', metavar='FILE', help='JMA Kobe NS record (default: '
                                                    '../shared/data/records/kobe_jma_1995/RSN1106_KOBE_KJM000.AT2)')
    _controller_param_options(p, ' (fixed, not searched)')
    p.add_argument('--table-model', metavar='FILE.yaml', help='every case on ' + TABLE_MODEL_HELP)
    engine = p.add_argument_group('engine', 'where the cases run (dask.distributed)')
    where = engine.add_mutually_exclusive_group()
    where.add_argument('--jobs', type=int, metavar='N',
                       help='worker processes of the local cluster (default: one per core)')
    where.add_argument('--scheduler', metavar='ADDRESS',
                       help='run on the cluster of a running "dask scheduler" (tcp://host:8786) instead')
    p.set_defaults(handler='cmd_tune')

    p = sub.add_parser('report', help='compare runs side by side, and campaigns (HTML and markdown)',
                       description='One self-contained HTML page (figures embedded) and a markdown summary of '
                                   'the runs, with the paper\'s values where a run is one of the paper\'s cases; '
                                   'a campaign directory adds its summary table and figures.')
    p.add_argument('runs', nargs='+', metavar='DIR', help='--out directories of shake-table run or campaign')
    p.add_argument('--out', required=True, metavar='DIR', help='output directory: report.html and report.md')
    p.set_defaults(handler='cmd_report')
    return parser


def _controller_param_options(p: argparse.ArgumentParser, which: str = '') -> None:
    """``--controller-param NAME=VALUE`` and ``--controller-params FILE.yaml``: the params of a controller of the
    contract (``nsbc_controller.registry.parse_params``)."""
    p.add_argument('--controller-param', action='append', default=[], metavar='NAME=VALUE',
                   help='a parameter of a controller of the contract (its context.params), the value read as a '
                        f'YAML scalar; repeatable, after those of --controller-params{which}')
    p.add_argument('--controller-params', action='append', default=[], metavar='FILE.yaml',
                   help=f'a YAML mapping of parameters of a controller of the contract; repeatable{which}')


def _engine_options(p: argparse.ArgumentParser) -> None:
    """Where the cases of a campaign or a benchmark run (dask.distributed)."""
    engine = p.add_argument_group('engine', 'where the cases run (dask.distributed)')
    engine.add_argument('--jobs', type=int, metavar='N',
                        help='worker processes of the local cluster (default: one per core)')
    engine.add_argument('--scheduler', metavar='ADDRESS',
                        help='run on the cluster of a running "dask scheduler" (tcp://host:8786) instead; graph '
                             'cases need workers started with --resources ros_graph=1')
    engine.add_argument('--scheduler-file', metavar='FILE', help='the same, by the scheduler\'s --scheduler-file')
    engine.add_argument('--wall-jobs', type=int, default=1, metavar='N',
                        help='wall-clock graph cases in flight at once (default 1: a wall-clock graph needs the '
                             'cores of its machine to hold the 1 kHz tick)')


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point."""
    parser = build_parser()
    args, rest = parser.parse_known_args(list(sys.argv[1:] if argv is None else argv))
    if args.command == 'target':               # the target parses its own options
        args.target_args = rest
    elif rest:                                 # the subcommand's usage, not the top level's
        subcommands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        subcommands.choices[args.command].error(f'unrecognized arguments: {" ".join(rest)}')
    # SIGTERM like SIGINT: before a run's own handling takes over (and after it), a signal ends the command with
    # exit status 6 and one line, never a traceback. SIGINT too, explicitly: a process started with SIGINT ignored
    # (a background job of a script) has no KeyboardInterrupt from Python otherwise, and kill -INT would do
    # nothing.
    previous = signal.signal(signal.SIGTERM, _terminate)
    previous_int = signal.signal(signal.SIGINT, _terminate)
    try:
        from shake_table_bringup import commands
        return int(getattr(commands, args.handler)(args))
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
        from table_plant.loop import EXIT_SIGNAL
        return EXIT_SIGNAL
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)


def _terminate(signum: int, _frame) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


if __name__ == '__main__':
    sys.exit(main())
