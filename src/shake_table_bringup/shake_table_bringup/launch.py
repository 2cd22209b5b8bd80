"""Starting the NDE graph: one process per node, the 1 kHz loop grouped in one process, or all composed in one.

The launcher turns a :class:`~shake_table_bringup.case.Case` into the nodes' parameters (one YAML file keyed
``node_name: ros__parameters:``, written next to the bag, with the run's identity ``run_id``), starts the nodes,
shows progress from the run's ``/experiment/status``, waits for every node to end - each wait bounded by
:class:`~shake_table_bringup.supervisor.Supervisor` - and then writes ``summary.json`` *from the bag*.

Before anything starts, :func:`~shake_table_bringup.preflight.preflight` checks the case; a failure writes
nothing. A recorder that died without finalising its bag (SIGKILL) is recovered from its flushed chunks. A run
in which the table never moved (refused, or stopped before it started) leaves ``summary.json`` saying why and no
bag.

Exit status of a run (``summary.json`` ``exit_code``): 0 finished; 2 a node refused its parameters; 3 limit; 4
peers missing or the ROS domain held by another experiment; 5 watchdog, a lost or hung node; 6 SIGINT/SIGTERM;
7 the table target; 8 finished but the bag misses messages (``status: incomplete``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import yaml

from metrics.analysis import read_run, summarize
from metrics.errors import BagError
from shake_table_bringup.case import DT, Case
from shake_table_bringup.domain import DomainLock
from shake_table_bringup.errors import CaseError
from shake_table_bringup.preflight import preflight

CLOCKS = ('wall', 'lockstep')
#: The plant's record of how the run ended, beside the bag (``table_plant`` parameter ``end_file``).
END_FILE = 'plant_end.json'
LAUNCHES = ('processes', 'composed', 'grouped')
#: --launch grouped: the 1 kHz loop in one process, the metrics nodes in another.
GROUPS = {'loop': ('table_plant', 'nsbc_controller', 'numerical_structure'), 'metrics': ('recorder', 'scorer')}
#: (package, executable, node name) of every node; the structure only in NDE mode.
NODES = (('metrics', 'recorder', 'recorder'), ('metrics', 'scorer', 'scorer'),
         ('numerical_structure', 'numerical_structure', 'numerical_structure'),
         ('nsbc_controller', 'nsbc_controller', 'nsbc_controller'), ('table_plant', 'table_plant', 'table_plant'))


def _structure_parameters(case: Case) -> dict:
    s = case.structure_model
    t = s.trilinear
    return {'structure': case.structure, 'm1': s.m1, 'c1': s.c1, 'k1': s.k1, 'delta11': t.delta11,
            'delta12': t.delta12, 'r11': t.r11, 'r12': t.r12}


def safety_parameters(case: Case) -> dict:
    """The plant's interlock parameters for ``case`` (``table_plant.node.declare_safety``)."""
    sf = case.safety
    out: dict = {'abort_ramp_time': sf.ramp_time, 'watchdog_steps': sf.watchdog_steps,
                 'growth_window': sf.growth_window, 'growth_factor': sf.growth_factor,
                 'growth_windows': sf.growth_windows, 'growth_floor': sf.growth_floor}
    for name, limit in sf.limits.items():
        out[f'limit_{name}'] = float(limit.bound)
        out[f'limit_{name}_action'] = limit.action
    return out


def graph_parameters(case: Case, clock: str, steps: int, bag_path: Path, peer_timeout: float = 30.0,
                     table_backend: str = 'simulated', target: str = '127.0.0.1:9870', run_id: str = '') -> dict:
    """Parameters of every node for ``case`` (the same physics as the offline simulation).

    With ``table_backend='udp'`` the plant drives the target at ``target`` instead of its model; the table's
    physics are then the target's. ``run_id`` binds every node to the run ("" = the nodes bind to the first
    plant they see waiting, as when started by hand).
    """
    noise = case.noise
    t = case.table
    plant = {'mode': case.mode, 'clock': clock, 'steps': steps, 'm0': t.m0, 'c0': t.c0, 'k0': t.k0,
             'delay': t.delay, 'fidelity': t.fidelity, 'friction': t.friction,
             'friction_velocity': t.friction_velocity, 'stroke': case.stroke, 'substeps': case.substeps,
             'noise_displacement_std': noise.displacement_std if noise else 0.0,
             'noise_acceleration_std': noise.acceleration_std if noise else 0.0,
             'noise_seed': noise.seed if noise else 0, 'peer_timeout': peer_timeout,
             'state_subscribers': 3 if case.mode == 'nde' else 2}
    plant.update(safety_parameters(case))
    plant.update({'table_backend': table_backend, 'target': target})
    if case.mode == 'mounted':
        plant.update(_structure_parameters(case))
    st = case.controller_settings
    controller = {'controller': case.controller, 'record': case.record or '', 'units': case.units or '',
                  'amplitude': float(case.amplitude),
                  'window': [float(v) for v in case.window] if case.window else [0.0],
                  'model_delay': st.model_delay, 'feedback_low_hz': st.feedback_band_hz[0],
                  'feedback_high_hz': st.feedback_band_hz[1], 'error_gain': st.error_gain,
                  'highpass_hz': st.highpass_hz, 'feedback_gain': st.feedback_gain,
                  'command_limit': min(case.safety.limits['command'].bound, case.stroke)}
    if case.model_tf is not None:
        controller['model_num'] = [float(v) for v in case.model_tf[0]]
        controller['model_den'] = [float(v) for v in case.model_tf[1]]
    else:
        m = case.model
        if m is None:
            s = case.structure_params
            controller.update({'m0': t.m0, 'c0': t.c0, 'k0': t.k0, 'm1': s.m1, 'c1': s.c1, 'k1': s.k1})
        else:
            controller.update({'m0': m.m0, 'c0': m.c0, 'k0': m.k0, 'm1': m.m1, 'c1': m.c1, 'k1': m.k1})
    if case.playback is not None:
        controller['playback'] = str(case.playback)
    params = {'table_plant': plant, 'nsbc_controller': controller,
              'scorer': {'controller': case.controller},
              'recorder': {'bag_path': str(bag_path), 'mode': 'nde' if case.mode == 'nde' else 'mounted'}}
    if case.mode == 'nde':
        structure = _structure_parameters(case)
        structure.update({'k0b': t.k0, 'velocity_switching_hz': case.velocity_switching_hz,
                          'substeps': case.substeps})
        params['numerical_structure'] = structure
    if run_id:
        for values in params.values():
            values['run_id'] = run_id
    return params


@dataclass
class RunOutcome:
    """What a graph run left behind."""

    summary: dict
    exit_codes: dict[str, int]
    out_dir: Path

    @property
    def exit_code(self) -> int:
        """The run's exit status (module docstring)."""
        return int(self.summary.get('exit_code', 0))


def _write_params(params: dict, path: Path) -> None:
    path.write_text(yaml.safe_dump({name: {'ros__parameters': p} for name, p in params.items()},
                                   sort_keys=False))


def _executable(package: str, exe: str) -> str:
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError as err:
        raise CaseError(f'package {package} is not installed (run scripts/bootstrap)') from err
    path = Path(prefix) / 'lib' / package / exe
    if not path.exists():
        raise CaseError(f'executable {path} not found (run scripts/bootstrap)')
    return str(path)


def _check_target(target: str) -> None:
    """The target's address parses and its host resolves (a typo is a parameter error, before anything starts)."""
    import socket

    from table_plant.udp_protocol import parse_address
    host, port = parse_address(target)
    try:
        socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
    except OSError as err:
        raise CaseError(f'--target {target}: cannot resolve the host {host!r} ({err})') from err


def run_graph(case: Case, out_dir: str | Path, clock: str = 'wall', launch: str = 'processes',
              duration: float | None = None, progress: Callable[[int, int], None] | None = None,
              peer_timeout: float = 30.0, realtime: bool = True, table_backend: str = 'simulated',
              target: str = '127.0.0.1:9870') -> RunOutcome:
    """Run ``case`` as a ROS 2 graph and summarise it from its bag.

    Parameters
    ----------
    case : Case
        The case (its ``mode`` decides NDE or mounted).
    out_dir : path
        Output directory; ``out_dir/bag`` must not exist.
    clock : str
        ``wall`` (1 kHz wall timer) or ``lockstep``.
    launch : str
        ``processes`` (one per node), ``grouped`` (the loop in one process, the metrics in another) or
        ``composed`` (one process, this one).
    duration : float, optional
        Run only the first ``duration`` seconds of the reference.
    progress : callable, optional
        ``progress(step, total)`` on every status update.
    realtime : bool
        Run the plant, controller and structure processes at a higher priority (negative nice) where permitted.
    table_backend, target : str
        ``simulated`` (the model inside the plant node) or ``udp`` (a real-time target at ``target``,
        HOST:PORT; ``shake-table target`` starts the stand-in).
    """
    from metrics.graph import new_run_id
    if clock not in CLOCKS:
        raise CaseError(f'clock must be one of {CLOCKS}, got {clock!r}')
    if launch not in LAUNCHES:
        raise CaseError(f'launch must be one of {LAUNCHES}, got {launch!r}')
    checked = preflight(case, duration)
    steps = checked.steps
    for warning in checked.warnings:                # before anything moves, and again in summary.json
        print(f'warning: {warning}', file=sys.stderr)
    from table_plant.backends import BACKENDS
    if table_backend not in BACKENDS:
        raise CaseError(f'table backend must be one of {BACKENDS}, got {table_backend!r}')
    if table_backend == 'udp':
        _check_target(target)
        if case.mode == 'mounted':
            raise CaseError('--table-backend udp runs the bare table (--mode nde or bare); a mounted structure '
                            'would have to be on the target')
    out = Path(out_dir)
    bag = out / 'bag'
    if bag.exists():
        raise CaseError(f'{bag} exists already: choose another --out or remove it')
    run_id = new_run_id()
    with DomainLock(run_id, out):        # another run on this domain: refused here, before anything is written
        out.mkdir(parents=True, exist_ok=True)
        params = graph_parameters(case, clock, steps, bag, peer_timeout, table_backend, target, run_id)
        params['table_plant']['end_file'] = str(out / END_FILE)
        params_file = out / 'params.yaml'
        _write_params(params, params_file)
        nodes = [n for n in NODES if n[2] in params]
        if launch in ('processes', 'grouped'):
            supervision = _run_processes(nodes, params_file, progress, run_id, peer_timeout, realtime,
                                         grouped=launch == 'grouped')
        else:
            t0 = os.times()
            supervision = _run_composed(nodes, params_file, progress, run_id)
            t1 = os.times()
            supervision.cpu['composed'] = (t1.user - t0.user) + (t1.system - t0.system)
    codes = supervision.codes
    summary = summarize_run(bag, codes, supervision)
    summary.update({'run_id': run_id, 'clock': clock, 'launch': launch, 'exit_codes': codes,
                    'cpu_s': supervision.cpu, 'settings': case.describe()})
    summary['input_warnings'] = list(checked.warnings)
    summary['exit_code'] = run_exit_code(summary, codes, 'loop' if launch == 'grouped' else 'table_plant')
    if summary['status'] != 'finished' and not summary.get('steps') and bag.exists() and not _holds_states(bag):
        import shutil
        shutil.rmtree(bag)               # the table never moved: no bag that looks like a run
        summary['bag_removed'] = 'no step ran'
    (out / 'summary.json').write_text(json.dumps(summary, indent=2, default=str))
    return RunOutcome(summary=summary, exit_codes=codes, out_dir=out)


def _plant_end(path: Path) -> dict | None:
    """The plant's record of the end of the run (``END_FILE``), or None."""
    try:
        end = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return end if end.get('state') in ('finished', 'aborted') else None


def _holds_states(bag: Path) -> bool:
    try:
        state = read_run(bag).topics.get('/table/state')
        return state is not None and state.steps.size > 0
    except BagError:
        return False


def run_exit_code(summary: dict, codes: dict[str, int], plant: str) -> int:
    """The exit status of a run (module docstring) from its summary and the exit status of its processes."""
    status = summary.get('status')
    if status == 'finished':
        return 0
    if status == 'incomplete':
        return 8
    if summary.get('launcher_exit_code'):
        return int(summary['launcher_exit_code'])
    code = codes.get(plant, 0)
    return code if code > 0 else 5


def summarize_run(bag: Path, codes: dict[str, int], supervision=None) -> dict:
    """summary.json of a run from its bag, recovering the bag first when the recorder died before finalising it.

    The status is the bag's (``finished``, ``incomplete`` when a message is missing, or ``aborted`` with the
    plant's reason); a run whose recorder died, whose plant ended without a final status, or in which the
    supervisor saw a node fail, is reported ``aborted`` with what is known. Processes the supervisor had to stop
    after the end are named (``stopped_by_launcher``, and a warning).
    """
    fault = supervision.fault if supervision is not None else ''
    if not bag.exists():
        end = _plant_end(bag.parent / END_FILE)
        out = {'status': 'aborted', 'steps': 0,
               'reason': fault or (end['reason'] if end else f'no bag was written (exit codes {codes})')}
        if supervision is not None and supervision.exit_code:
            out['launcher_exit_code'] = supervision.exit_code
        return out
    recovered = None
    if not (bag / 'metadata.yaml').exists():
        from metrics.recovery import recover_bag
        try:
            report = recover_bag(bag)
        except BagError as err:
            return {'status': 'aborted', 'steps': 0,
                    'reason': f'the recorder ended without finalising {bag}, and it could not be recovered: {err}'
                              + (f'; {fault}' if fault else '')}
        recovered = {'messages': report.messages, 'chunks': report.chunks,
                     'truncated_bytes': report.truncated_bytes, 'original': str(bag) + '.killed'}
    summary = summarize(read_run(bag), DT)
    warnings = summary.setdefault('warnings', [])
    end = _plant_end(bag.parent / END_FILE)
    if end is not None and summary['status'] not in ('finished', 'aborted', 'incomplete'):
        # The plant ended the run but its status never reached the recorder (it ended before it was discovered,
        # or the recorder died): the plant's own record of the end.
        summary.update({'status': end['state'], 'reason': end['reason'], 'steps': summary['steps'] or end['step']})
    if recovered is not None:
        summary['bag_recovered'] = recovered
    recorder = codes.get('recorder', codes.get('metrics'))
    stopped = supervision.stopped if supervision is not None else {}
    if recorder is not None and recorder < 0 and not any(n in stopped for n in ('recorder', 'metrics')):
        summary['status'] = 'aborted'
        summary['reason'] = (f'recorder killed by {signal.Signals(-recorder).name}; the bag was recovered up to '
                             f'its last flush (step {summary["steps"]})'
                             + (f'; the run: {summary["reason"]}' if summary.get('reason') else ''))
    elif fault:
        summary['reason'] = fault + (f"; the run: {summary['reason']}" if summary.get('reason') else '')
        summary['status'] = 'aborted'
    elif summary['status'] not in ('finished', 'aborted', 'incomplete'):
        summary['reason'] = f'the run ended in state {summary["status"]!r} (exit codes {codes})'
        summary['status'] = 'aborted'
    if supervision is not None and supervision.exit_code:
        summary['launcher_exit_code'] = supervision.exit_code
    if summary['status'] == 'finished':
        for name, code in codes.items():
            if code != 0 and name not in stopped:
                warnings.append(f'{name} exited with status {code} after the run had finished (its log: '
                                f'logs/{name}.log)')
    if stopped:
        summary['stopped_by_launcher'] = dict(stopped)
        warnings.append('stopped by the launcher: ' + '; '.join(f'{n} ({why})' for n, why in stopped.items()))
    if recovered is not None and summary['status'] == 'finished':
        warnings.append(f'the bag was recovered from its flushed chunks ({recovered["messages"]} messages)')
    return summary


class _Monitor:
    """Follows this run's /experiment/status in the launcher (another run's is ignored)."""

    def __init__(self, context, run_id: str, on_status) -> None:
        import rclpy

        from metrics.graph import STATUS_TOPIC, latched_qos, run_tag
        from shake_table_msgs.msg import ExperimentStatus
        self.node = rclpy.create_node('shake_table_launcher', context=context)
        tag = run_tag(run_id)

        def callback(msg) -> None:
            if msg.run == tag:
                on_status(msg)
        self.node.create_subscription(ExperimentStatus, STATUS_TOPIC, callback, latched_qos())


#: Nice values: the nodes of the 1 kHz loop high, the recorder and scorer low - they catch up from their
#: queues (reliable QoS, deep history) when the loop leaves them a core. SCHED_FIFO was tried and rejected:
#: rclpy's executors spin while they wait for their DDS threads, and a FIFO process starves those threads.
LOOP_NICE = {'table_plant': -15, 'nsbc_controller': -12, 'numerical_structure': -12, 'recorder': 10, 'scorer': 10}


def _raise_priority(pid: int, name: str) -> bool:
    """Renice a loop node when this user may (root or CAP_SYS_NICE); say so when it may not."""
    nice = LOOP_NICE.get(name)
    if nice is None:
        return False
    try:
        os.setpriority(os.PRIO_PROCESS, pid, nice)
        return True
    except (PermissionError, OSError) as err:
        print(f'shake-table run: cannot raise the priority of {name} ({err}); running it at normal priority',
              file=sys.stderr)
        return False


def _run_processes(nodes, params_file: Path, progress, run_id: str, peer_timeout: float, realtime: bool = True,
                   grouped: bool = False):
    import rclpy

    from metrics.node_main import StopFlag, make_executor
    from shake_table_bringup.supervisor import Supervisor
    procs = {}
    log_dir = params_file.parent / 'logs'
    log_dir.mkdir(exist_ok=True)
    logs, log_paths = {}, {}
    present = {name for _, _, name in nodes}
    if grouped:
        jobs = [(group, [sys.executable, '-m', 'shake_table_bringup.compose',
                         *[n for n in members if n in present]])
                for group, members in GROUPS.items()]
    else:
        jobs = [(name, [sys.executable, _executable(package, exe)]) for package, exe, name in nodes]
    context = rclpy.context.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = StopFlag()
    old = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    stop.install()
    executor = make_executor(context)
    try:
        for name, cmd in jobs:
            cmd = cmd + ['--ros-args', '--params-file', str(params_file)]
            log_paths[name] = log_dir / f'{name}.log'
            logs[name] = open(log_paths[name], 'w')   # a file, not a pipe: a chatty node never blocks
            # process_group=0: the terminal's Ctrl-C reaches the launcher, which stops the run in order.
            procs[name] = subprocess.Popen(cmd, stdout=logs[name], stderr=subprocess.STDOUT, text=True,
                                           process_group=0)
            if realtime:
                _raise_priority(procs[name].pid, 'table_plant' if name == 'loop' else
                                'recorder' if name == 'metrics' else name)
        supervisor = Supervisor(procs, log_paths, 'loop' if grouped else 'table_plant', run_id, peer_timeout,
                                progress)
        monitor = _Monitor(context, run_id, supervisor.on_status)
        executor.add_node(monitor.node)
        while supervisor.step(stop):
            executor.spin_once(timeout_sec=0.1)
        executor.remove_node(monitor.node)
        monitor.node.destroy_node()
    finally:
        for name, proc in procs.items():            # never leave a node behind (an exception above)
            if proc.returncode is None and proc.poll() is None:
                proc.kill()
                proc.wait()
        executor.shutdown()
        rclpy.shutdown(context=context)
        signal.signal(signal.SIGINT, old[0])
        signal.signal(signal.SIGTERM, old[1])
        for f in logs.values():
            f.close()
    return supervisor.finish()


def _run_composed(nodes, params_file: Path, progress, run_id: str):
    import rclpy

    from metrics.node_main import StopFlag, close_nodes, make_executor, spin_nodes
    from shake_table_bringup.compose import create
    from shake_table_bringup.supervisor import Supervision
    context = rclpy.context.Context()
    rclpy.init(args=['--ros-args', '--params-file', str(params_file)], context=context,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = StopFlag()
    old = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    stop.install()
    created = []
    executor = make_executor(context)
    result = Supervision()

    def on_status(msg) -> None:
        result.started |= msg.state == 1
        result.step = int(msg.step)
        if progress is not None and msg.total_steps:
            progress(int(msg.step), int(msg.total_steps))
    try:
        for _pkg, _exe, name in nodes:
            created.append(create(name, context))
        monitor = _Monitor(context, run_id, on_status)
        executor.add_node(monitor.node)
        spin_nodes(created, executor, stop, context)
        executor.remove_node(monitor.node)
        monitor.node.destroy_node()
        result.codes = {node.get_name(): int(getattr(node, 'exit_code', 0)) for node in created}
    finally:
        close_nodes(created, executor, stop)
        rclpy.shutdown(context=context)
        signal.signal(signal.SIGINT, old[0])
        signal.signal(signal.SIGTERM, old[1])
    return result
