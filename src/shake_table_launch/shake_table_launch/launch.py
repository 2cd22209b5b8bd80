"""Starting the NDE graph: one process per node, the 1 kHz loop grouped in one process, or all composed in one.

The launcher turns a :class:`~shake_table_experiment.case.Case` into the nodes' parameters
(:mod:`~shake_table_launch.node_parameters`, written next to the bag), starts the nodes of
:data:`shake_table_graph.registry.NODES`, shows progress from the run's ``/experiment/status``, waits for every
node to end - each wait bounded by :class:`~shake_table_launch.supervisor.Supervisor` - and then writes
``summary.json`` *from the bag* (:mod:`~shake_table_launch.run_summary`).

Before anything starts, :func:`~shake_table_experiment.preflight.preflight` checks the case; a failure writes
nothing. A recorder that died without finalising its bag (SIGKILL) is recovered from its flushed chunks. A run
in which the table never moved (refused, or stopped before it started) leaves ``summary.json`` saying why and no
bag. The exit statuses are listed in :mod:`~shake_table_launch.run_summary`.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from metrics import strict_json
from metrics.bag import estimate_bag_bytes
from nsbc_controller.registry import is_external
from shake_table_experiment.case import Case
from shake_table_experiment.choices import DT
from shake_table_experiment.domain import DomainLock
from shake_table_experiment.errors import CaseError
from shake_table_experiment.outputs import OutputLock, check_free_space, check_new_run_dir, mark_directory
from shake_table_experiment.preflight import preflight
from shake_table_graph.cpu import machine_id, shared_cpu
from shake_table_graph.registry import EXTERNAL_CAPABLE, NODES, spec
from shake_table_graph.topics import COMMAND_TOPIC
from shake_table_launch.node_parameters import graph_parameters, write_params
from shake_table_launch.run_summary import END_FILE, holds_states, run_exit_code, summarize_run

CLOCKS = ('wall', 'lockstep')
LAUNCHES = ('processes', 'composed', 'grouped')


@dataclass
class RunOutcome:
    """What a graph run left behind."""

    summary: dict
    exit_codes: dict[str, int]
    out_dir: Path

    @property
    def exit_code(self) -> int:
        """The run's exit status (:mod:`~shake_table_launch.run_summary`)."""
        return int(self.summary.get('exit_code', 0))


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
              target: str = '127.0.0.1:9870', live: int | None = None, run_id: str | None = None,
              live_decimation: int = 1, external: Sequence[str] = (), live_host: str = '127.0.0.1') -> RunOutcome:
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
    live : int, optional
        Serve the run live to Foxglove on this WebSocket port (the live node, in the metrics process).
    run_id : str, optional
        The run's identity (default: a new one, :func:`~shake_table_graph.topics.new_run_id`).
    live_decimation : int
        The live view serves every this many steps of the per-step topics (for a slow link).
    external : sequence of str
        Nodes not started here (:data:`~shake_table_graph.registry.EXTERNAL_CAPABLE`): their parameters are in
        ``out/params.yaml`` as for the others, the command that starts one is printed, and the plant waits for
        them, bounded by ``EXTERNAL_WAIT_S`` (``--controller external`` makes the controller one of them).
    live_host : str
        The address the live view listens on (loopback by default; another one opens it to that network).
    """
    from shake_table_graph.topics import new_run_id
    if clock not in CLOCKS:
        raise CaseError(f'clock must be one of {CLOCKS}, got {clock!r}')
    if launch not in LAUNCHES:
        raise CaseError(f'launch must be one of {LAUNCHES}, got {launch!r}')
    if case.table_model is not None and case.table_model.controller_path.enabled:
        raise CaseError('the table model\'s controller_path is offline only (shake-table simulate, campaign): on '
                        'the graph the controller reads the one TableState the plant publishes, which the scorer '
                        'scores; set controller_path.enabled: false to run it here')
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
    ramp = case.safety.ramp_steps(DT)
    definition = case.structure_definition()
    # an OpenSees model tells its floors only once built: counted as 20 for the estimate
    storeys = (definition.storeys or 20) if definition is not None and case.storey_every else 0
    check_free_space(out, estimate_bag_bytes(steps + ramp, case.mode, storeys, case.storey_every),
                     f"the run's bag ({steps} steps and the ramp's {ramp})")
    run_id = run_id or new_run_id()
    # as offline, step 0's command is the controller's own (a plug-in's initial_command()); asked before anything
    # is written, so that a controller that fails to answer it leaves no directory behind
    controller = checked.prepared[1]
    initial_command = float(controller.initial_commands()[0]) if controller is not None else 0.0
    own_controller_node = is_external(case.controller)   # a node of the user's own, with the contract's context
    external = _external_nodes(case, external, own_controller_node)
    if external:        # a node started by hand needs the time to be started
        peer_timeout = max(peer_timeout, EXTERNAL_WAIT_S)
    # Another command writing into this directory, or another run on this domain: refused here, before anything
    # is written; what the directory holds is checked once it is held.
    with OutputLock(out, 'run', run_id), DomainLock(run_id, out):
        check_new_run_dir(out)
        out.mkdir(parents=True, exist_ok=True)
        mark_directory(out, 'run', run_id)
        kept_model = keep_structure_model(case.structure_file, out) if case.structure_file else None
        params = graph_parameters(case, clock, steps, bag, peer_timeout, table_backend, target, run_id, live,
                                  live_decimation, live_host)
        params['table_plant']['end_file'] = str(out / END_FILE)
        if case.table_model is not None:             # the plant reads it; the run directory keeps it
            from table_plant.physical import write_table_model
            write_table_model(case.table_model, out / 'table_model.yaml')
            params['table_plant']['table_model'] = str(out / 'table_model.yaml')
        params['table_plant']['initial_command'] = initial_command
        # An external controller node of this machine runs on the plant's clock CPU (shake_table_graph.cpu): a
        # pause of that vCPU then holds both, where on another it made the node's answers late
        shared = shared_cpu() if own_controller_node and clock == 'wall' else None
        if shared is not None:
            params['table_plant']['clock_cpu'] = shared
        params_file = out / 'params.yaml'
        write_params(params, params_file)
        nodes = [node.name for node in NODES if node.name in params and node.name not in external]
        if own_controller_node:
            write_controller_context(case, checked.prepared[0], out, run_id, clock, shared)
            print(f'external  waiting up to {peer_timeout:g} s for your controller node to answer on '
                  f'{COMMAND_TOPIC} (run {run_id}): start it now, e.g. python examples/controllers/external_node.py '
                  f'--run {out} (its context: {out}/controller_context.json, {out}/reference.csv; '
                  'docs/controllers.md)', file=sys.stderr, flush=True)
        for name in external:
            if name == 'nsbc_controller' and own_controller_node:
                continue
            print(f'external  waiting up to {peer_timeout:g} s for {name} (run {run_id}): start it now, here or '
                  f'on another machine of this ROS domain (docs/network.md), with\n'
                  f'          {start_command(name, params_file)}', file=sys.stderr, flush=True)
        if launch in ('processes', 'grouped'):
            supervision = _run_processes(nodes, params_file, progress, run_id, peer_timeout, realtime,
                                         grouped=launch == 'grouped', live=live, live_host=live_host)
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
    summary['external_nodes'] = [_external_label(name, supervision.answering) for name in external]
    if kept_model is not None:
        summary['structure_model'] = kept_model
    summary['exit_code'] = run_exit_code(summary, codes, 'loop' if launch == 'grouped' else 'table_plant')
    if summary['status'] != 'finished' and not summary.get('steps') and bag.exists() and not holds_states(bag):
        import shutil
        shutil.rmtree(bag)               # the table never moved: no bag that looks like a run
        summary['bag_removed'] = 'no step ran'
    write_summary(out, summary)
    return RunOutcome(summary=summary, exit_codes=codes, out_dir=out)


#: How long a run with a node started by hand (``--external``, ``--controller external``) waits for it [s].
EXTERNAL_WAIT_S = 120.0


def _external_label(name: str, answering: dict[str, list[str]]) -> str:
    """An external node as the summary names it: by its own node name, as the graph named it while the run was up
    (``controller /external_pd``), else by the graph's name for it."""
    from shake_table_graph.topics import COMMAND_TOPIC, DISTURBANCE_TOPIC
    topic, role = (COMMAND_TOPIC, 'controller') if name == 'nsbc_controller' else (DISTURBANCE_TOPIC, 'structure')
    seen = [n for n in answering.get(topic, []) if '_NODE_NAME_UNKNOWN_' not in n]
    return f'{role} {", ".join(seen)}' if seen else name


def _external_nodes(case: Case, asked: Sequence[str], own_controller_node: bool) -> tuple[str, ...]:
    """The nodes of the run that are started by hand: those asked for, and the controller's with ``--controller
    external``; a node the case has not (the mounted mode's structure) is refused."""
    names = set(asked) | ({'nsbc_controller'} if own_controller_node else set())
    for name in names:
        if name not in EXTERNAL_CAPABLE:
            raise CaseError(f'{name} cannot be external; a node started by hand is one of '
                            f'{", ".join(EXTERNAL_CAPABLE)}')
    if 'numerical_structure' in names and case.mode != 'nde':
        raise CaseError(f'--external numerical_structure: the {case.mode} mode has no structure node (the '
                        'structure is on the table, in the plant); the numerical structure node is NDE\'s '
                        '(--mode nde)')
    return tuple(n for n in EXTERNAL_CAPABLE if n in names)


def start_command(name: str, params_file: Path) -> str:
    """The command that starts node ``name`` of a run by hand: ``scripts/run-node PACKAGE EXECUTABLE --ros-args
    --params-file RUN/params.yaml`` (the script as a path from the current directory where it is below it; on
    another machine, the same in its checkout, with ``params.yaml`` copied there)."""
    import shlex
    node = spec(name)
    root = os.environ.get('SHAKE_TABLE_ROOT')      # set by scripts/env.sh, which every script enters
    script = Path(root, 'scripts', 'run-node') if root else Path('scripts', 'run-node')
    with contextlib.suppress(ValueError):
        script = script.relative_to(Path.cwd())
    return shlex.join([str(script), node.package, node.executable, '--ros-args', '--params-file',
                       str(params_file.resolve())])


#: The format tag of ``controller_context.json``.
CONTEXT_FORMAT = 'shake-table-controller-context/1'


def write_controller_context(case: Case, reference, out: Path, run_id: str, clock: str,
                             cpu: int | None = None) -> None:
    """What an external controller node is made with (the contract's context, docs/controllers.md), as files of
    the run directory: ``controller_context.json`` (the run, its tag and its warm-up's, the period, the model, the
    mode, the params, the topics, and ``cpu``: the plant's clock CPU, ``{"index": cpu, "boot_id": ...}`` for a
    node of the same machine to run on, or null) and ``reference.csv`` (step, acceleration, velocity,
    displacement, exact decimal floats). The JSON is written last, whole (renamed into place): a node that sees it
    can read both."""
    from shake_table_graph.topics import STATE_TOPIC, STATUS_TOPIC, run_tag, warmup_tag
    context = case.controller_context(reference)
    rows = zip(range(context.steps), context.reference_acceleration.tolist(), context.reference_velocity.tolist(),
               context.reference_displacement.tolist())
    with open(out / 'reference.csv', 'w') as f:
        f.write('step,acceleration_m_s2,velocity_m_s,displacement_m\n')
        f.writelines(f'{k},{a!r},{v!r},{d!r}\n' for k, a, v, d in rows)
    doc = {'format': CONTEXT_FORMAT, 'run_id': run_id, 'run_tag': run_tag(run_id), 'warmup_tag': warmup_tag(run_id),
           'clock': clock,
           'dt': context.dt, 'steps': context.steps, 'mode': context.mode,
           'model': {'numerator': list(context.model.numerator), 'denominator': list(context.model.denominator),
                     'delay_s': context.model.delay_s},
           'params': dict(context.params), 'reference': 'reference.csv',
           'topics': {'state': STATE_TOPIC, 'command': COMMAND_TOPIC, 'status': STATUS_TOPIC},
           'cpu': None if cpu is None else {'index': cpu, 'boot_id': machine_id()}}
    tmp = out / 'controller_context.json.tmp'
    tmp.write_text(json.dumps(doc, indent=1))
    tmp.replace(out / 'controller_context.json')


def write_summary(out: Path, summary: dict) -> None:
    """``out/summary.json``, written whole (a temporary file renamed); where it cannot be written (a full disk) the
    summary is printed to standard error instead, with why, and ``summary['summary_file']`` says so."""
    text = strict_json.dumps(summary, indent=2)
    tmp = out / 'summary.json.tmp'
    try:
        tmp.write_text(text)
        tmp.replace(out / 'summary.json')
    except OSError as err:
        with contextlib.suppress(OSError):
            tmp.unlink()
        summary['summary_file'] = f'not written ({err.strerror or err}): printed to standard error'
        print(f'shake-table run: {out}/summary.json cannot be written ({err.strerror or err}); the summary:\n{text}',
              file=sys.stderr)


def keep_structure_model(path: str, out: Path) -> dict:
    """Copy a run's structure model file into ``out/structure_model/`` and return where it came from, where the
    copy is and its SHA-256: a run directory says exactly which structure it ran, even once the file is edited."""
    import hashlib
    import shutil
    source = Path(path)
    copy = out / 'structure_model' / source.name
    copy.parent.mkdir(exist_ok=True)
    shutil.copy2(source, copy)
    return {'path': str(source.resolve()), 'copy': str(copy.relative_to(out)),
            'sha256': hashlib.sha256(copy.read_bytes()).hexdigest()}


class _Monitor:
    """Follows this run's /experiment/status in the launcher (another run's is ignored) and notes the nodes that
    publish the answers (``answering``: an external node is named by its own name)."""

    def __init__(self, context, run_id: str, on_status) -> None:
        import rclpy

        from shake_table_graph.qos import latched_qos
        from shake_table_graph.topics import STATUS_TOPIC, run_tag
        from shake_table_msgs.msg import ExperimentStatus
        self.node = rclpy.create_node('shake_table_launcher', context=context)
        self.answering: dict[str, list[str]] = {}
        tag = run_tag(run_id)

        def callback(msg) -> None:
            if msg.run == tag:
                self.look()
                on_status(msg)
        self.node.create_subscription(ExperimentStatus, STATUS_TOPIC, callback, latched_qos())
        # from the launch on, not from the start: a lockstep run can start and end (and a node started by hand
        # leave the graph) between two of the launcher's looks at its status
        self.node.create_timer(self.LOOK_PERIOD_S, self.look)

    #: How often the graph is asked for the answering nodes until each topic has one it names [s].
    LOOK_PERIOD_S = 0.1

    def look(self) -> None:
        """Note the nodes that publish the answers, by the names the graph gives them, until each topic has one it
        names: this process learns a node started by hand, and its name, some time after the node is up."""
        from shake_table_graph.topics import COMMAND_TOPIC, DISTURBANCE_TOPIC
        for topic in (COMMAND_TOPIC, DISTURBANCE_TOPIC):
            if not any('_NODE_NAME_UNKNOWN_' not in n for n in self.answering.get(topic, [])):
                self.answering[topic] = sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                                               for i in self.node.get_publishers_info_by_topic(topic))


def _raise_priority(pid: int, name: str, nice: int) -> bool:
    """Renice a node's process (:attr:`~shake_table_graph.registry.NodeSpec.nice`) when this user may (root or
    CAP_SYS_NICE); say so when it may not."""
    try:
        os.setpriority(os.PRIO_PROCESS, pid, nice)
        return True
    except (PermissionError, OSError) as err:
        print(f'shake-table run: cannot raise the priority of {name} ({err}); running it at normal priority',
              file=sys.stderr)
        return False


#: How long a run waits for the live view's WebSocket server before it starts the other nodes [s].
LIVE_START_S = 20.0


def _wait_for_live_view(port: int, host: str, proc: subprocess.Popen, timeout: float) -> bool:
    """Whether the live view serves on ``host:port`` within ``timeout`` s (False at once if ``proc`` ends)."""
    from metrics.live_client import serving
    host = '127.0.0.1' if host == '0.0.0.0' else host      # every interface: this machine's is one of them
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if serving(port, host):
            return True
        time.sleep(0.05)
    return False


def _run_processes(nodes: list[str], params_file: Path, progress, run_id: str, peer_timeout: float,
                   realtime: bool = True, grouped: bool = False, live: int | None = None,
                   live_host: str = '127.0.0.1'):
    from shake_table_graph.registry import GROUPS
    from shake_table_launch.supervisor import Supervisor
    from shake_table_graph.runtime import Runtime
    procs = {}
    log_dir = params_file.parent / 'logs'
    logs, log_paths = {}, {}
    if grouped:
        jobs = [(group, [sys.executable, '-m', 'shake_table_graph.compose', *[n for n in members if n in nodes]],
                 spec(members[0]).nice) for group, members in GROUPS.items()
                if any(n in nodes for n in members)]
    else:
        # The live view first: alone, it subscribes once the run is running, so it must be up by then or it
        # misses the start of the run (a short lockstep run: all of it).
        jobs = [(name, [sys.executable, _executable(spec(name).package, spec(name).executable)], spec(name).nice)
                for name in sorted(nodes, key=lambda n: n != 'live')]
    try:
        with Runtime() as runtime:
            # made once the runtime's handler has SIGINT/SIGTERM: a signal from here on ends the run with its
            # summary, never with a KeyboardInterrupt in between
            log_dir.mkdir(exist_ok=True)
            for name, cmd, nice in jobs:
                cmd = cmd + ['--ros-args', '--params-file', str(params_file)]
                log_paths[name] = log_dir / f'{name}.log'
                logs[name] = open(log_paths[name], 'w')   # a file, not a pipe: a chatty node never blocks
                # process_group=0: the terminal's Ctrl-C reaches the launcher, which stops the run in order.
                procs[name] = subprocess.Popen(cmd, stdout=logs[name], stderr=subprocess.STDOUT, text=True,
                                               process_group=0)
                if realtime:
                    _raise_priority(procs[name].pid, name, nice)
                if name == 'live' and not grouped and live is not None \
                        and not _wait_for_live_view(live, live_host, procs[name], LIVE_START_S):
                    print(f'shake-table run: the live view did not listen on port {live} within {LIVE_START_S:g} s '
                          f'(see {log_paths[name]}); starting the run without waiting for it', file=sys.stderr)
            supervisor = Supervisor(procs, log_paths, 'loop' if grouped else 'table_plant', run_id, peer_timeout,
                                    progress)
            monitor = _Monitor(runtime.context, run_id, supervisor.on_status)
            runtime.executor.add_node(monitor.node)
            while supervisor.step(runtime.stop):
                runtime.executor.spin_once(timeout_sec=0.1)
            supervisor.result.answering = monitor.answering
            runtime.executor.remove_node(monitor.node)
            monitor.node.destroy_node()
    finally:
        for proc in procs.values():                 # never leave a node behind (an exception above)
            if proc.returncode is None and proc.poll() is None:
                proc.kill()
                proc.wait()
        for f in logs.values():
            f.close()
    return supervisor.finish()


def _run_composed(nodes: list[str], params_file: Path, progress, run_id: str):
    from shake_table_launch.supervisor import Supervision
    from shake_table_graph import intra
    from shake_table_graph.registry import create
    from shake_table_graph.runtime import Runtime
    created = []
    result = Supervision()

    def on_status(msg) -> None:
        result.started |= msg.state == 1
        result.step = int(msg.step)
        if progress is not None and msg.total_steps:
            progress(int(msg.step), int(msg.total_steps))
    with Runtime(['--ros-args', '--params-file', str(params_file)]) as runtime, intra.composed(nodes):
        try:
            for name in nodes:
                created.append(create(name, runtime.context))
            monitor = _Monitor(runtime.context, run_id, on_status)
            runtime.executor.add_node(monitor.node)
            runtime.spin(created)
            result.answering = monitor.answering
            runtime.executor.remove_node(monitor.node)
            monitor.node.destroy_node()
            result.codes = {node.get_name(): int(getattr(node, 'exit_code', 0)) for node in created}
        finally:
            runtime.close(created)
    return result
