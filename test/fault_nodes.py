"""Fault injection for the safety tests: faulty versions of the graph's nodes, and helpers to run a graph with
them composed in-process or with the real nodes one process per node (to kill or signal one of them).

The faulty nodes are subclasses of the real ones that change only what they publish, from ``fault_step`` on.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np
import rclpy
import yaml

from metrics.analysis import read_run
from nsbc_controller.node import NSBCControllerNode
from numerical_structure.node import NumericalStructureNode
from shake_table_experiment.case import Case
from shake_table_launch.node_parameters import graph_parameters
from shake_table_launch.run_summary import summarize_run
from shake_table_graph import intra
from shake_table_graph.registry import NODES, RUN_NODES, create
from shake_table_graph.runtime import Runtime
from shake_table_graph.topics import raw_run_tag
from shake_table_graph.wire import CONTROLLER_COMMAND, STRUCTURE_DISTURBANCE, step_of
from table_plant.loop import CONTROLLER as CONTROLLER_NODE

ROOT = Path(__file__).resolve().parents[1]
#: sitecustomize that injects SHAKE_TABLE_FAULT into the node processes (see its docstring).
FAULTS = ROOT / 'test' / 'fault_injection'
GRAPH = RUN_NODES


class RunEndedFirst(RuntimeError):
    """The run ended before the step a test waited for (to inject its fault there): on the wall clock, a stall of
    the machine may end it through the watchdog first (:func:`ended_by_a_stall` tells)."""


def _stalling(base):
    """``base`` holding back the answers to states ``fault_step .. fault_step + fault_delay_steps - 1`` and
    publishing them together with the next one: a stall of that many steps."""

    class Stalling(base):
        def __init__(self, **kwargs) -> None:
            super().__init__(**kwargs)
            self.fault_step = self.declare_parameter('fault_step', 1000).value
            self.delay = self.declare_parameter('fault_delay_steps', 20).value
            self._held: deque = deque()
            real = self.pub.publish

            def publish(raw: bytes) -> None:          # the nodes publish CDR bytes (shake_table_graph.wire)
                # the run's steps (a warm-up answer has the warm-up's tag and steps of its own)
                if self.fault_step <= step_of(raw) < self.fault_step + self.delay and raw_run_tag(raw) == self.run.tag:
                    self._held.append(raw)
                    return
                while self._held:
                    real(self._held.popleft())
                real(raw)
            self.pub.publish = publish
    Stalling.__name__ = f'Stalling{base.__name__}'
    return Stalling


DelayedStructure = _stalling(NumericalStructureNode)
DelayedController = _stalling(NSBCControllerNode)


class NaNStructure(NumericalStructureNode):
    """Answers the state of ``fault_step`` with a NaN disturbance."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.fault_step = self.declare_parameter('fault_step', 1000).value
        real = self.pub.publish

        def publish(raw: bytes) -> None:
            msg = STRUCTURE_DISTURBANCE.read(raw)
            if msg.step == self.fault_step and msg.run == self.run.tag:
                raw = STRUCTURE_DISTURBANCE.replace(raw, disturbance=float('nan'))
            real(raw)
        self.pub.publish = publish


class ColdStructure(NumericalStructureNode):
    """Answers the run's states but none of the warm-up's, as a node written before the warm-up would."""

    def _on_warmup(self, msg, tag: int) -> None:
        pass


class ColdController(NSBCControllerNode):
    """Answers the run's states but none of the warm-up's."""

    def _on_warmup(self, msg, tag: int) -> None:
        pass


class JumpController(NSBCControllerNode):
    """Adds ``fault_offset`` metres to the command answering the state of ``fault_step``."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.fault_step = self.declare_parameter('fault_step', 1000).value
        self.offset = self.declare_parameter('fault_offset', 0.5).value
        real = self.pub.publish

        def publish(raw: bytes) -> None:
            msg = CONTROLLER_COMMAND.read(raw)
            if msg.step == self.fault_step and msg.run == self.run.tag:
                raw = CONTROLLER_COMMAND.replace(raw, command=msg.command + self.offset)
            real(raw)
        self.pub.publish = publish


def write_params(case: Case, clock: str, steps: int, out: Path, overrides: dict | None = None,
                 run_id: str = '') -> Path:
    """The graph's parameter file for ``case``, with per-node ``overrides`` merged in; with ``run_id`` every node is
    bound to that run from the start, as ``shake-table run`` binds them ('' = to the first run each one sees)."""
    params = graph_parameters(case, clock, steps, out / 'bag', run_id=run_id)
    params['table_plant']['end_file'] = str(out / 'plant_end.json')     # as the launcher does
    for node, values in (overrides or {}).items():
        params.setdefault(node, {}).update(values)
    path = out / 'params.yaml'
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({n: {'ros__parameters': p} for n, p in params.items()}))
    return path


def run_composed(case: Case, clock: str, steps: int, out: Path, faulty: dict | None = None,
                 overrides: dict | None = None, extra=(), in_process=GRAPH) -> tuple[dict, dict]:
    """Run the graph composed in this process with some nodes replaced by ``faulty`` classes (and ``extra``
    node factories ``f(context)`` spun beside them); the loop's nodes among ``in_process`` deliver to each other
    in the process (shake_table_graph.intra), the others through the middleware.

    Returns the exit code of each node and the run's summary (from its bag).
    """
    params = write_params(case, clock, steps, out, overrides)
    nodes = []
    with Runtime(['--ros-args', '--params-file', str(params)], handle_signals=False) as runtime, \
            intra.composed(in_process):
        try:
            for name in GRAPH:
                cls = (faulty or {}).get(name)
                nodes.append(cls(context=runtime.context) if cls is not None else create(name, runtime.context))
            others = [make(runtime.context) for make in extra]
            for node in others:
                runtime.executor.add_node(node)
            runtime.spin(nodes)
            for node in others:
                runtime.executor.remove_node(node)
                node.destroy_node()
            codes = {n.get_name(): int(getattr(n, 'exit_code', 0)) for n in nodes}
        finally:
            runtime.close(nodes)
    return codes, summarize_run(out / 'bag', codes)


def _ended(proc) -> str:
    """What a ``shake-table`` process that ended before the awaited status printed ('' while it runs)."""
    if proc is None or proc.poll() is None:
        return ''
    output = proc.stdout.read() if proc.stdout is not None else ''
    return f'the run ended (exit {proc.returncode}) before it: {output[-4000:]}'


def wait_for_status(accept, timeout: float = 60.0, describe=lambda: '', what: str = 'the awaited status', proc=None):
    """Block until the plant publishes an /experiment/status for which ``accept(msg)`` is true; return it.

    With ``proc`` (the ``shake-table`` process of the run), a run that ends first fails at once with its output."""
    from shake_table_graph.qos import latched_qos
    from shake_table_graph.topics import STATUS_TOPIC
    from shake_table_msgs.msg import ExperimentStatus
    seen = []
    with Runtime(handle_signals=False) as runtime:
        node = rclpy.create_node('fault_probe', context=runtime.context)
        node.create_subscription(ExperimentStatus, STATUS_TOPIC, lambda m: seen.append(m) if accept(m) else None,
                                 latched_qos())
        runtime.executor.add_node(node)
        deadline = time.monotonic() + timeout
        try:
            while not seen:
                ended = _ended(proc)
                if ended:
                    raise RunEndedFirst(f'no {what}: {ended}')
                if time.monotonic() > deadline:
                    raise TimeoutError(f'no {what} in {timeout:g} s: {describe()}')
                runtime.spin_once(0.05)
        finally:
            runtime.close([node])
    return seen[0]


def wait_for_step(step: int, timeout: float = 60.0, describe=lambda: '', run_dir: Path | None = None,
                  proc=None) -> None:
    """Block until the plant's /experiment/status reports ``step`` or more (it comes once per second); with
    ``run_dir``, only the status of that directory's run (its ``params.yaml``'s run id): a plant of an earlier
    test still on the domain has a latched status of its own."""
    tag = None
    if run_dir is not None:
        from shake_table_graph.topics import run_tag
        deadline = time.monotonic() + timeout
        params = run_dir / 'params.yaml'
        while not params.is_file():
            ended = _ended(proc)
            if ended:
                raise RuntimeError(f'no {params}: {ended}')
            if time.monotonic() > deadline:
                raise TimeoutError(f'no {params} in {timeout:g} s: {describe()}')
            time.sleep(0.05)
        run_id = yaml.safe_load(params.read_text())['table_plant']['ros__parameters']['run_id']
        tag = run_tag(run_id)
    wait_for_status(lambda m: m.step >= step and (tag is None or m.run == tag), timeout, describe,
                    f'status of step {step}', proc)


class StatusProbe:
    """A participant that follows the run ``run_id`` for the whole of that run: the plant's /experiment/status
    (which comes once a second) and the recorder's and the scorer's /experiment/progress (every 20 ms: the steps
    they hold, so a fault can be injected at a step to within 20 ms, not within the status's second).

    Made before the graph starts and closed after it ends: a participant that joins or leaves the domain mid-run
    makes every process of the graph match or unmatch its endpoints at once, which stalled a process-per-node
    graph on 2 cores for tens of milliseconds - long enough, under a raised watchdog, for the stand-ins to drift
    and the command-rate interlock to trip (the flaky fault test of issue 27).
    """

    def __init__(self, run_id: str) -> None:
        from shake_table_graph.qos import latched_qos
        from shake_table_graph.topics import PROGRESS_TOPIC, STATUS_TOPIC, run_tag
        from shake_table_msgs.msg import ExperimentStatus, RunProgress
        self.step = -1
        self.ended: str | None = None
        self.runtime = Runtime(handle_signals=False).__enter__()
        self.node = rclpy.create_node('fault_probe', context=self.runtime.context)
        tag = run_tag(run_id)

        def status(msg) -> None:
            if msg.run != tag:           # the latched status of an earlier test's plant still on the domain
                return
            if msg.state == ExperimentStatus.RUNNING:
                self.step = max(self.step, int(msg.step))
            elif msg.state in (ExperimentStatus.FINISHED, ExperimentStatus.ABORTED):
                self.ended = f'the run had ended at step {msg.step} ({msg.reason or "finished"})'

        def progress(msg) -> None:       # steps a node holds: the plant has run at least as many
            if msg.run == tag and self.ended is None:
                self.step = max(self.step, int(msg.steps))
        self.node.create_subscription(ExperimentStatus, STATUS_TOPIC, status, latched_qos())
        self.node.create_subscription(RunProgress, PROGRESS_TOPIC, progress, 100)
        self.runtime.executor.add_node(self.node)

    def wait_for_step(self, step: int, timeout: float, describe=lambda: '') -> None:
        """Block until a status or a progress report says the run is running at ``step`` or beyond.

        A probe that discovers the plant late (seconds, on a busy machine) sees the latched status of a run that
        has already ended: that raises at once, so that a fault meant for the middle of a run is never injected
        after its end and taken for one the run missed."""
        deadline = time.monotonic() + timeout
        while self.step < step:
            if self.ended is not None:
                raise RunEndedFirst(f'no running status of step {step}: {self.ended}: {describe()}')
            if time.monotonic() > deadline:
                raise TimeoutError(f'no status of step {step} in {timeout:g} s: {describe()}')
            self.runtime.spin_once(0.05)

    def close(self) -> None:
        """Leave the domain."""
        if self.node is not None:
            self.runtime.close([self.node])
            self.runtime.__exit__(None, None, None)
            self.node = None


class ProcessGraph:
    """The real nodes through ``scripts/run-node``, one process each, or in the processes of ``groups`` (name ->
    nodes, composed by ``shake_table_graph.compose`` as the grouped launch does); a status probe that lives as
    long as the graph tells the step.

    A context manager: leaving it kills what still runs and closes the probe, so that a test that fails midway
    leaves no node behind to hold the ROS domain against the next test (one CI failure became four that way).
    """

    def __init__(self, params: Path, groups: dict[str, tuple[str, ...]] | None = None,
                 fault: str | None = None) -> None:
        self.params = params
        env = dict(os.environ)
        if fault is not None:            # test/fault_injection: SHAKE_TABLE_FAULT=<fault>:<node>
            env['SHAKE_TABLE_FAULT'] = fault
            env['PYTHONPATH'] = f'{FAULTS}:{env.get("PYTHONPATH", "")}'

        self.logs = {}
        self.procs: dict[str, subprocess.Popen] = {}
        run_id = yaml.safe_load(params.read_text())['table_plant']['ros__parameters'].get('run_id', '')
        if not run_id:
            raise ValueError(f'{params}: table_plant.run_id is empty; a ProcessGraph needs the run bound to an id '
                             '(write_params(..., run_id=new_run_id())) to tell its status from an earlier test\'s')
        self.probe = StatusProbe(run_id)
        specs = {s.name: s for s in NODES if not s.optional}
        groups = groups or {name: (name,) for name in specs}
        self.process_of = {node: group for group, nodes in groups.items() for node in nodes}
        for group, nodes in groups.items():
            if len(nodes) == 1:
                spec = specs[nodes[0]]
                command = [str(ROOT / 'scripts' / 'run-node'), spec.package, spec.executable]
            else:
                command = [sys.executable, '-m', 'shake_table_graph.compose', *nodes]
            log = open(params.parent / f'{group}.log', 'w')
            self.logs[group] = log
            self.procs[group] = subprocess.Popen([*command, '--ros-args', '--params-file', str(params)],
                                                 stdout=log, stderr=subprocess.STDOUT, env=env)

    def wait_for_step(self, step: int, timeout: float = 60.0) -> None:
        """Block until the run is at ``step`` or beyond (:meth:`StatusProbe.wait_for_step`)."""
        self.probe.wait_for_step(step, timeout, self.log_tail)

    def signal(self, name: str, sig: int = signal.SIGKILL) -> float:
        """Send ``sig`` to one node; return the wall time at which it was sent."""
        t = time.time()
        self.procs[name].send_signal(sig)
        return t

    def wait(self, timeout: float = 90.0) -> dict[str, int]:
        """Exit code of every node (negative: killed by that signal)."""
        deadline = time.monotonic() + timeout
        codes = {}
        try:
            for name, proc in self.procs.items():
                codes[name] = proc.wait(timeout=max(1.0, deadline - time.monotonic()))
        finally:
            self.close()
        return codes

    def close(self) -> None:
        """Kill the processes that still run, close their logs and the probe (idempotent)."""
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        for log in self.logs.values():
            log.close()
        self.probe.close()

    def __enter__(self) -> ProcessGraph:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def log_tail(self, name: str = 'table_plant', lines: int = 15) -> str:
        """The last lines a node (the process that holds it) printed."""
        path = self.params.parent / f'{self.process_of.get(name, name)}.log'
        return '\n'.join(path.read_text().splitlines()[-lines:]) if path.exists() else ''


class Run:
    """``scripts/shake-table run ...`` in the background, its output lines time-stamped as they come."""

    def __init__(self, out, *args: str, fault: str | None = None) -> None:
        env = dict(os.environ)
        if fault is not None:
            env['SHAKE_TABLE_FAULT'] = fault
            env['PYTHONPATH'] = f'{FAULTS}:{env.get("PYTHONPATH", "")}'
        self.out = out
        self.t0 = time.monotonic()
        self.proc = subprocess.Popen([str(ROOT / 'scripts' / 'shake-table'), 'run', '--out', str(out), *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
        self.lines: list[tuple[float, str]] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append((time.monotonic(), line.rstrip('\n')))

    def wait(self, timeout: float) -> int:
        try:
            code = self.proc.wait(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
        self._reader.join(timeout=5)
        self.ended = time.monotonic()
        return code

    @property
    def output(self) -> str:
        return '\n'.join(line for _, line in self.lines)

    def when(self, text: str) -> float:
        """When the first line holding ``text`` was printed."""
        for t, line in self.lines:
            if text in line:
                return t
        raise AssertionError(f'{text!r} not in the output:\n{self.output}')

    @property
    def summary(self) -> dict:
        return json.loads((self.out / 'summary.json').read_text())



if __name__ == '__main__':
    sys.exit('fault_nodes.py is a test helper; run the tests: scripts/test test/test_faults.py')


#: The test cases' stroke bound [m] and the default ramp to neutral (1 s) [steps].
STROKE_LIMIT = 0.28
RAMP_STEPS = 1000


def assert_ramped_bag(bag, trip_step: int, complete=('/table/state', '/controller/command'),
                      lost: dict[str, int] | None = None, ramp_cut: bool = False) -> None:
    """Every state and answer up to the trip is in the bag once; then the ramp to neutral; never near the stroke.

    ``lost``: the run's own count of the messages it lost per topic (``summary['lost_by_topic']``), where a stall
    of the recorder itself ended the run - the messages missing before the trip must be among those counted (None:
    none may be missing). ``ramp_cut``: the table's own fault ended the ramp before neutral (the UDP backend's
    faults): its states run from the trip to that end, all of them driven by the interlock."""
    run = read_run(bag)
    assert run.status == 'aborted' and run.steps_run == trip_step
    state = run.topics['/table/state']
    for topic in complete:
        data = run.topics[topic]
        assert data.duplicates == 0, topic
        missing = int(np.count_nonzero(np.isnan(data.stamps[:trip_step])))
        assert missing <= (lost or {}).get(topic, 0), (
            f'{topic}: {missing} messages before the abort are missing; the run counted {(lost or {}).get(topic, 0)}')
    present = ~np.isnan(state.stamps)
    flags = state.fields['interlocked']
    assert not np.any(flags[:trip_step][present[:trip_step]]), 'the interlock drove before it tripped'
    ramp = flags[trip_step:]
    assert np.all(ramp[present[trip_step:]] == 1.0), 'every state after the trip is of the ramp'
    assert ramp.size <= RAMP_STEPS if ramp_cut else ramp.size == RAMP_STEPS, (ramp.size, ramp_cut)
    # The table input w = u + u_d: during the ramp, ``command`` carries all of it.
    w = state.fields['command'] + state.fields['disturbance']
    if present[trip_step - 1] and np.all(present[trip_step:]):
        assert ramp_cut or w[-1] == 0.0
        # The raised cosine from the input applied last (table_plant.safety.NeutralRamp), read back from its first
        # step: that input is the last state's, or - where the table's own watchdog tripped on a step it had
        # already been given - that step's, which no state reports.
        start = 2.0 * w[trip_step] / (1.0 + np.cos(np.pi / RAMP_STEPS))
        assert abs(start - w[trip_step - 1]) <= 2.5e-3, 'the ramp starts where the input was (no step)'
        i = np.arange(1, ramp.size + 1)
        np.testing.assert_allclose(w[trip_step:], start * 0.5 * (1.0 + np.cos(np.pi * i / RAMP_STEPS)), rtol=0,
                                   atol=1e-12, err_msg='the ramp to neutral is the raised cosine')
    assert np.nanmax(np.abs(state.fields['displacement'])) < STROKE_LIMIT


#: The reasons a stall of the machine ends a wall-clock run with (exit 5): the answer watchdog, naming the node it
#: waited for, or a progress peer's silence, naming the peer (table_plant.loop). A 300 ms stop of a VM is a real
#: fault and the watchdog is right to trip on it; a wall-clock test accepts it and checks that it was handled.
STALL_REASON = re.compile(r'watchdog: no answer from (?P<answer>udp target|controller \S+|\S+)(?: [\d.]+:\d+)? '   # the target's address
                          r'for \d+ consecutive steps|(?P<peer>recorder|scorer) silent for [\d.]+ s')
#: The nodes a stall's reason may name.
STALL_NODES = frozenset(spec.name for spec in NODES) | {'recorder', 'scorer', 'udp target'}


#: The other way a stall of an answering node ends a wall-clock run (exit 3): its answers return after late steps
#: covered by stand-ins (the feed-forward continued along its slope, table_plant.loop), and the first one differs
#: from the last stand-in by more than the command-rate interlock allows. Seen with ``--watchdog-steps 500`` and
#: one process per node: the controller's process stopped for ~60 ms, the answer that came back 3.3-6.3 mm off.
RETURN_REASON = re.compile(r'command_rate limit: .* at step (?P<step>\d+)')


def stalled_node(reason: str | None) -> str | None:
    """The node that the reason of a run ended by a stall of the machine names (:data:`STALL_REASON`), else None."""
    found = STALL_REASON.search(reason or '')
    if found is None:
        return None
    node = found.group('answer') or found.group('peer')
    # a controller of the user's is named by its file, entry point or node (registry.answering_name)
    return CONTROLLER_NODE if node.startswith('controller ') else node


def returned_from_a_stall(summary: dict, bag: Path) -> bool:
    """Whether the command-rate interlock ended the run on the controller's first answer after a stall: the reason
    is :data:`RETURN_REASON` and the bag's last state before the trip was driven by a stand-in (a late command)."""
    found = RETURN_REASON.search(summary.get('reason') or '')
    if summary.get('status') != 'aborted' or found is None or int(found.group('step')) != int(summary['steps']):
        return False
    state = read_run(bag).topics['/table/state']
    before = int(summary['steps']) - 1
    return before >= 0 and not np.isnan(state.stamps[before]) and state.fields['late_answers'][before] >= 1


#: A run refused by its warm-up (``table_plant.loop``): the nodes named, each with its best run in time.
WARMUP_REFUSAL = re.compile(r'^warm-up: (.+?) \(\d+ in a row at best, \d+ of \d+ late\)')


def refused_by_the_warmup(summary: dict, bag: Path, plant_exit: int | None = None) -> bool:
    """Whether the machine kept an answering node from keeping up with the warm-up, so that the run was refused
    before the table moved - checked in full: exit 4, the reason naming the node(s) and saying the table did not
    move, no step taken and no state in the bag (where there is one). False when the run did not end so."""
    reason = summary.get('reason') or ''
    if summary.get('status') != 'aborted' or not WARMUP_REFUSAL.match(reason):
        return False
    assert summary.get('exit_code', 4) == 4 and plant_exit in (None, 4), (summary, plant_exit)
    assert reason.endswith('the table did not move') and not summary.get('steps'), summary
    if bag.exists() and (bag / 'metadata.yaml').exists():
        state = read_run(bag).topics.get('/table/state')
        assert state is None or state.steps.size == 0, 'a refused run has states in its bag'
    print(f'a stall of the machine kept a node from the warm-up, handled: {reason}')
    return True


def ended_by_a_stall(summary: dict, bag: Path, complete=('/table/state', '/controller/command'),
                     plant_exit: int | None = None, fault_steps: tuple[int, float] | None = None) -> bool:
    """Whether the machine ended a wall-clock run through the watchdog (a stall tripped it), checked in full; or
    kept a node from keeping up with the warm-up (:func:`refused_by_the_warmup`).

    True when the summary's reason is a watchdog trip or a peer's silence (:data:`STALL_REASON`), or the
    command-rate interlock on the controller's return from a stall (:func:`returned_from_a_stall`, exit 3), at a step outside
    ``fault_steps`` where given (``(first, last)``: the steps in which the test's own fault may trip the watchdog,
    ``(500, inf)`` from a fault at step 500 on; a trip within them is the fault's, under test) - and then also:
    exit 5 (3 for the return; ``plant_exit`` is the plant process's own status, where the test has it apart from the summary's), the
    reason naming a node of the graph, the ramp to neutral complete (or ended by the table's own fault, where the
    reason says so) and the bag complete up to the trip - where the stalled node is the recorder or the scorer,
    missing only messages the run itself counted (:func:`assert_ramped_bag`). False when the run did not end so
    (nothing else is checked).
    """
    if refused_by_the_warmup(summary, bag, plant_exit):
        return True
    node, code = stalled_node(summary.get('reason')), 5
    if node is None and returned_from_a_stall(summary, bag):
        node, code = CONTROLLER_NODE, 3
    if summary.get('status') != 'aborted' or node is None:
        return False
    if fault_steps is not None and fault_steps[0] < int(summary['steps']) <= fault_steps[1]:
        return False
    assert node in STALL_NODES, f'a watchdog trip naming no node of the graph: {summary["reason"]}'
    assert summary.get('exit_code', code) == code and plant_exit in (None, code), (summary, plant_exit)
    # A stalled recorder or scorer (the whole graph in one process: all of its subscriptions) may have lost messages
    # before its silence tripped the run: the run counts them. The table's own fault may end the ramp (UDP).
    assert_ramped_bag(bag, int(summary['steps']), complete=complete,
                      lost=summary.get('lost_by_topic') if node in ('recorder', 'scorer') else None,
                      ramp_cut='the ramp was ended by the table' in summary['reason'])
    print(f'a stall of the machine ended this run, handled: {summary["reason"]}')
    return True


def lost_to_a_stall(summary: dict, plant_exit: int | None = None) -> bool:
    """Whether a stall of the machine held the run's readers past what their queues hold (``STEP_DEPTH``, 1 s), so
    that the run reached its end with messages missing - checked in full: it is never called finished. True when
    the status is ``incomplete``, and then also: the plant ended cleanly (exit 0: it ran the reference out), the
    lost messages are counted per topic and named in the reason, and the run's exit status is 8. False otherwise.

    Seen beside 2 busy processes with the whole graph in one process (``run_composed``): the plant, 425 ms stopped
    at step 1001 and then behind its clock for a second, left the recorder's and the scorer's queues to overflow
    (400 states of steps 1257-1724 missing in both), while they went on reporting progress."""
    if summary.get('status') != 'incomplete':
        return False
    from shake_table_launch.run_summary import run_exit_code
    lost, by_topic = summary['lost_messages'], summary['lost_by_topic']
    assert lost > 0 and sum(by_topic.values()) == lost, summary
    assert all(topic in summary['reason'] for topic, n in by_topic.items() if n), summary['reason']
    assert plant_exit in (None, 0) and run_exit_code(summary, {}, 'table_plant') == 8, (summary, plant_exit)
    print(f'the machine stalled the readers past their queues, reported as such: {summary["reason"]}')
    return True


def assert_finished_or_watchdog(summary: dict, bag: Path, complete=('/table/state', '/controller/command'),
                                plant_exit: int | None = None) -> bool:
    """A wall-clock run's end, as it may legitimately be on any machine, checked in full; True when it finished.

    - finished: no message lost, exit 0;
    - ended by the watchdog (a stall of the machine tripped it): :func:`ended_by_a_stall`;
    - run out with messages lost (a stall held the readers past their queues): :func:`lost_to_a_stall`.
    """
    if summary['status'] == 'finished':
        assert summary['lost_messages'] == 0, summary.get('lost_by_topic', summary)
        assert summary.get('exit_code', 0) == 0 and plant_exit in (None, 0), (summary, plant_exit)
        run = read_run(bag)
        for topic in complete:           # each step once: nothing of the warm-up (its own tag) in the bag
            steps = run.topics[topic].steps
            assert np.array_equal(np.sort(steps), np.arange(summary['steps'])), (topic, steps[:5], steps.size)
        return True
    assert ended_by_a_stall(summary, bag, complete, plant_exit) or lost_to_a_stall(summary, plant_exit), (
        f'neither finished nor a watchdog trip nor messages lost to a stall: {summary}')
    return False
