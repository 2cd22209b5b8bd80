"""Starting the NDE graph: one process per node (default) or all nodes composed in one process.

The launcher turns a :class:`~shake_table_bringup.case.Case` into the nodes' parameters (one YAML file keyed
``node_name: ros__parameters:``, written next to the bag), starts the nodes, shows progress from
``/experiment/status``, waits for every node to end, and then writes ``summary.json`` *from the bag*.

Before anything starts, :func:`~shake_table_bringup.preflight.preflight` checks the case; a failure writes
nothing. A recorder that died without finalising its bag (SIGKILL) is recovered from its flushed chunks.

Signals: the nodes run in their own process group, so a terminal's Ctrl-C reaches the launcher only. The first
SIGINT/SIGTERM is passed on to the table plant, which ramps the table to neutral and ends the run (the other nodes
follow its status); a node still up ``GRACE_S`` later, or any node after a second signal, gets SIGINT, and
SIGKILL ``KILL_AFTER_S`` after that.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import yaml

from metrics.analysis import read_run, summarize
from metrics.errors import BagError
from shake_table_bringup.case import DT, Case
from shake_table_bringup.errors import CaseError
from shake_table_bringup.preflight import preflight

CLOCKS = ('wall', 'lockstep')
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
                     table_backend: str = 'simulated', target: str = '127.0.0.1:9870') -> dict:
    """Parameters of every node for ``case`` (the same physics as the offline simulation).

    With ``table_backend='udp'`` the plant drives the target at ``target`` instead of its model; the table's
    physics are then the target's.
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
    return params


@dataclass
class RunOutcome:
    """What a graph run left behind."""

    summary: dict
    exit_codes: dict[str, int]
    out_dir: Path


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
        ``processes`` (one per node) or ``composed`` (one process).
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
    if clock not in CLOCKS:
        raise CaseError(f'clock must be one of {CLOCKS}, got {clock!r}')
    if launch not in LAUNCHES:
        raise CaseError(f'launch must be one of {LAUNCHES}, got {launch!r}')
    steps = preflight(case).steps
    from table_plant.backends import BACKENDS
    from table_plant.udp_protocol import parse_address
    if table_backend not in BACKENDS:
        raise CaseError(f'table backend must be one of {BACKENDS}, got {table_backend!r}')
    if table_backend == 'udp':
        parse_address(target)
        if case.mode == 'mounted':
            raise CaseError('--table-backend udp runs the bare table (--mode nde or bare); a mounted structure '
                            'would have to be on the target')
    if duration is not None:
        if not duration > 0.0:
            raise CaseError(f'duration must be > 0 s, got {duration}')
        steps = min(steps, int(round(duration / DT)))
    out = Path(out_dir)
    bag = out / 'bag'
    if bag.exists():
        raise CaseError(f'{bag} exists already: choose another --out or remove it')
    out.mkdir(parents=True, exist_ok=True)
    params = graph_parameters(case, clock, steps, bag, peer_timeout, table_backend, target)
    params_file = out / 'params.yaml'
    _write_params(params, params_file)
    nodes = [n for n in NODES if n[2] in params]
    cpu: dict[str, float] = {}
    if launch in ('processes', 'grouped'):
        codes = _run_processes(nodes, params_file, progress, cpu, realtime, grouped=launch == 'grouped')
    else:
        t0 = os.times()
        codes = _run_composed(nodes, params_file, progress)
        t1 = os.times()
        cpu['composed'] = (t1.user - t0.user) + (t1.system - t0.system)
    summary = summarize_run(bag, codes)
    summary.update({'clock': clock, 'launch': launch, 'exit_codes': codes, 'cpu_s': cpu,
                    'settings': case.describe()})
    (out / 'summary.json').write_text(json.dumps(summary, indent=2, default=str))
    return RunOutcome(summary=summary, exit_codes=codes, out_dir=out)


def summarize_run(bag: Path, codes: dict[str, int]) -> dict:
    """summary.json of a run from its bag, recovering the bag first when the recorder died before finalising it.

    The status is the bag's (``finished``, or ``aborted`` with the plant's reason); a run whose recorder died, or
    whose plant ended without a final status, is reported ``aborted`` with what is known.
    """
    if not bag.exists():
        return {'status': 'aborted', 'reason': f'no bag was written (exit codes {codes})'}
    recovered = None
    if not (bag / 'metadata.yaml').exists():
        from metrics.recovery import recover_bag
        try:
            report = recover_bag(bag)
        except BagError as err:
            return {'status': 'aborted', 'reason': f'the recorder ended without finalising {bag}, and it could not '
                                                  f'be recovered: {err}'}
        recovered = {'messages': report.messages, 'chunks': report.chunks,
                     'truncated_bytes': report.truncated_bytes, 'original': str(bag) + '.killed'}
    summary = summarize(read_run(bag), DT)
    if recovered is not None:
        summary['bag_recovered'] = recovered
    recorder = codes.get('recorder', codes.get('metrics'))
    if recorder is not None and recorder < 0:
        summary['status'] = 'aborted'
        summary['reason'] = (f'recorder killed by {signal.Signals(-recorder).name}; the bag was recovered up to '
                             f'its last flush (step {summary["steps"]})'
                             + (f'; the run: {summary["reason"]}' if summary.get('reason') else ''))
    elif summary['status'] not in ('finished', 'aborted'):
        summary['reason'] = f'the run ended in state {summary["status"]!r} (exit codes {codes})'
        summary['status'] = 'aborted'
    return summary


class _Monitor:
    """Follows /experiment/status in the launcher for progress."""

    def __init__(self, context, progress):
        import rclpy
        from metrics.graph import STATUS_TOPIC, latched_qos
        from shake_table_msgs.msg import ExperimentStatus
        self.node = rclpy.create_node('shake_table_launcher', context=context)
        self.progress = progress
        self.node.create_subscription(ExperimentStatus, STATUS_TOPIC, self._on_status, latched_qos())

    def _on_status(self, msg) -> None:
        if self.progress is not None and msg.total_steps:
            self.progress(int(msg.step), int(msg.total_steps))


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


def _run_processes(nodes, params_file: Path, progress, cpu: dict, realtime: bool = True,
                   grouped: bool = False) -> dict[str, int]:
    import rclpy
    from metrics.node_main import StopFlag, make_executor
    procs = {}
    log_dir = params_file.parent / 'logs'
    log_dir.mkdir(exist_ok=True)
    logs = {}
    present = {name for _, _, name in nodes}
    if grouped:
        jobs = [(group, [sys.executable, '-m', 'shake_table_bringup.compose',
                         *[n for n in members if n in present]])
                for group, members in GROUPS.items()]
    else:
        jobs = [(name, [sys.executable, _executable(package, exe)]) for package, exe, name in nodes]
    for name, cmd in jobs:
        cmd = cmd + ['--ros-args', '--params-file', str(params_file)]
        logs[name] = open(log_dir / f'{name}.log', 'w')   # a file, not a pipe: a chatty node never blocks
        # process_group=0: the terminal's Ctrl-C reaches the launcher, which stops the run in order.
        procs[name] = subprocess.Popen(cmd, stdout=logs[name], stderr=subprocess.STDOUT, text=True,
                                       process_group=0)
        if realtime:
            _raise_priority(procs[name].pid, 'table_plant' if name == 'loop' else
                            'recorder' if name == 'metrics' else name)
    context = rclpy.context.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = StopFlag()
    old = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    stop.install()
    monitor = _Monitor(context, progress)
    executor = make_executor(context)
    executor.add_node(monitor.node)
    by_pid = {p.pid: name for name, p in procs.items()}
    codes: dict[str, int] = {}
    plant = 'loop' if grouped else 'table_plant'
    stage, stage_time = 0, 0.0
    try:
        while len(codes) < len(procs):
            executor.spin_once(timeout_sec=0.1)
            while True:                  # reap with wait4 to get each node's CPU time
                try:
                    pid, status, usage = os.wait4(-1, os.WNOHANG)
                except ChildProcessError:
                    break
                if pid == 0 or pid not in by_pid:
                    break
                name = by_pid[pid]
                codes[name] = os.waitstatus_to_exitcode(status)
                procs[name].returncode = codes[name]
                cpu[name] = usage.ru_utime + usage.ru_stime
            stage, stage_time = _forward_stop(stop, stage, stage_time, procs, codes, plant)
    finally:
        executor.remove_node(monitor.node)
        monitor.node.destroy_node()
        executor.shutdown()
        rclpy.shutdown(context=context)
        signal.signal(signal.SIGINT, old[0])
        signal.signal(signal.SIGTERM, old[1])
        for f in logs.values():
            f.close()
    return codes


#: After the plant has been signalled, how long the run may take to end by itself, then after SIGINT [s].
GRACE_S, KILL_AFTER_S = 30.0, 10.0


def _forward_stop(stop, stage: int, stage_time: float, procs: dict, codes: dict, plant: str) -> tuple[int, float]:
    """Pass a stop request on in stages: the plant first, then SIGINT to everyone, then SIGKILL."""
    if not stop:
        return stage, stage_time
    now = time.monotonic()
    alive = [name for name in procs if name not in codes]
    if stage == 0:
        if plant in alive:
            procs[plant].send_signal(signal.Signals[stop.signal_name])   # the plant reports what it got
            return 1, now
        stage = 1
        stage_time = now - GRACE_S
    if stage == 1 and (stop.count > 1 or now - stage_time > GRACE_S):
        for name in alive:
            procs[name].send_signal(signal.SIGINT)
        return 2, now
    if stage == 2 and now - stage_time > KILL_AFTER_S:
        for name in alive:
            print(f'shake-table run: {name} did not stop within {KILL_AFTER_S:g} s of SIGINT: killing it',
                  file=sys.stderr)
            procs[name].kill()
        return 3, now
    return stage, stage_time


def _run_composed(nodes, params_file: Path, progress) -> dict[str, int]:
    import rclpy
    from metrics.node_main import StopFlag, close_nodes, make_executor, spin_nodes
    from shake_table_bringup.compose import create
    context = rclpy.context.Context()
    rclpy.init(args=['--ros-args', '--params-file', str(params_file)], context=context,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = StopFlag()
    old = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    stop.install()
    created = []
    executor = make_executor(context)
    try:
        for _pkg, _exe, name in nodes:
            created.append(create(name, context))
        monitor = _Monitor(context, progress)
        executor.add_node(monitor.node)
        spin_nodes(created, executor, stop, context)
        executor.remove_node(monitor.node)
        monitor.node.destroy_node()
        codes = {node.get_name(): int(getattr(node, 'exit_code', 0)) for node in created}
    finally:
        close_nodes(created, executor, stop)
        rclpy.shutdown(context=context)
        signal.signal(signal.SIGINT, old[0])
        signal.signal(signal.SIGTERM, old[1])
    return codes
