"""Reading a run back from its bag: signals aligned by step, scores recomputed, timing and losses.

Nothing is analysed from memory: ``shake-table run`` writes its summary from the bag through this module. The
topics are found by their message type (``shake_table_msgs/msg/TableState`` ...), not by name, so this module
needs neither ROS nor the graph's plumbing, and a bag recorded with remapped topics reads the same.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from scipy.signal import correlate, correlation_lags

from metrics import strict_json
from metrics.bag import MSG_PACKAGE, project_typestore
from metrics.errors import BagError, SignalMismatchError
from metrics.scores import score_present

STATUS_NAMES = {0: 'waiting', 1: 'running', 2: 'finished', 3: 'aborted', 4: 'stopping'}
#: Units of the columns of signals.csv, written into their names (``reference_m_s2``).
SIGNAL_UNITS = {'reference': 'm_s2', 'acceleration': 'm_s2', 'displacement': 'm', 'command': 'm',
                'feedforward': 'm', 'feedback': 'm', 'nonlinear_signal': 'm_s2', 'drift': 'm',
                'restoring_force': 'N'}
#: The per-step messages and the fields read from them, by message type (``shake_table_msgs/msg/<name>``).
_FIELDS = {
    'TableState': ('displacement', 'acceleration', 'command', 'disturbance', 'structure_force', 'structure_drift',
                  'structure_restoring_force', 'late_answers', 'interlocked'),
    'ControllerCommand': ('command', 'feedforward', 'feedback', 'next_feedforward'),
    'StructureDisturbance': ('disturbance', 'force', 'drift', 'restoring_force', 'table_velocity'),
}
#: The fields of a ``ControllerCommand`` of the versions before the controller's diagnostics (a bag keeps the
#: definition it was recorded with): the echoed reference and NSBC's two signals, read as diagnostics.
_LEGACY_COMMAND = ('reference_acceleration', 'model_acceleration', 'nonlinear_signal', 'measured_acceleration')


@dataclass
class TopicData:
    """One per-step topic: fields by step (NaN where a step is missing), duplicates counted."""

    steps: np.ndarray
    fields: dict[str, np.ndarray]
    stamps: np.ndarray          # header stamps [s] (NaN where missing)
    duplicates: int


@dataclass
class StoreyData:
    """The storey-by-storey response of a structure model (``StoreyResponse``, decimated): one row per message."""

    steps: np.ndarray               # (k,) the steps they answer
    drift: np.ndarray               # (k, storeys) [m]
    shear: np.ndarray               # (k, storeys) [N]
    floor_acceleration: np.ndarray  # (k, storeys) [m/s^2]

    @property
    def storeys(self) -> int:
        """Number of storeys."""
        return int(self.drift.shape[1]) if self.drift.ndim == 2 else 0


@dataclass
class RunData:
    """Everything a bag holds about one run."""

    path: Path
    topics: dict[str, TopicData]
    status: str
    reason: str
    steps_run: int
    total_steps: int
    online_score: dict | None
    message_counts: dict[str, int] = field(default_factory=dict)
    #: The bag's topic of each per-step message type (``TableState`` -> ``/table/state``).
    topic_of: dict[str, str] = field(default_factory=dict)
    #: The structure model's storeys (None when the bag has no ``StoreyResponse``).
    storeys: StoreyData | None = None
    #: The run's own reference r''[k] (``ExperimentReference``, written by the recorder); None for a bag without
    #: one (an identification, or a bag recorded before the reference was written into it).
    reference: np.ndarray | None = None
    #: The controller's diagnostics, in order (``ControllerSignals``; a bag of an earlier version: NSBC's two and
    #: the echoes its commands carried): each is a field of :attr:`command` by its name.
    diagnostic_names: tuple[str, ...] = ()
    #: The commands are of a version before the diagnostics (they carry the echoed reference).
    legacy_commands: bool = False
    #: Messages of other runs (another run tag) the recorder ignored, as it wrote last into the bag; None when the
    #: bag has no such count (a recovered bag, or one of an earlier version).
    foreign_messages: int | None = None

    def reference_of(self, n: int) -> np.ndarray | None:
        """The reference of the first ``n`` steps, what the run is scored against: the bag's own reference (zero
        beyond its end: the ramp to neutral); for a bag recorded before it held one, the reference the built-in
        controllers echoed in their commands (NaN where a command is missing); None when there is neither."""
        if self.reference is not None:
            out = np.zeros(n)
            m = min(n, self.reference.size)
            out[:m] = self.reference[:m]
            return out
        command = self.command
        if command is not None and self.legacy_commands:
            return _padded(command.fields['reference_acceleration'], n)
        return None

    def of_type(self, name: str) -> TopicData | None:
        """The per-step topic whose messages are ``shake_table_msgs/msg/<name>``, or None when the bag has none."""
        topic = self.topic_of.get(name)
        return self.topics.get(topic) if topic is not None else None

    @property
    def state(self) -> TopicData | None:
        """The table's states (``TableState``)."""
        return self.of_type('TableState')

    @property
    def command(self) -> TopicData | None:
        """The controller's commands (``ControllerCommand``)."""
        return self.of_type('ControllerCommand')

    @property
    def disturbance(self) -> TopicData | None:
        """The numerical structure's disturbances (``StructureDisturbance``)."""
        return self.of_type('StructureDisturbance')

    def complete_steps(self) -> int:
        """Leading steps present on both the state and the command topic."""
        state, command = self.state, self.command
        if state is None or command is None:
            return 0
        n = min(state.steps.size, command.steps.size)
        ok = (~np.isnan(state.fields['acceleration'][:n]) & ~np.isnan(command.fields['command'][:n]))
        bad = np.flatnonzero(~ok)
        return int(n if bad.size == 0 else bad[0])


def read_run(bag: str | Path) -> RunData:
    """Read a run's bag (rosbags, no ROS needed)."""
    path = Path(bag)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    store = project_typestore()
    raw: dict[str, dict[int, tuple]] = {}
    topic_of: dict[str, str] = {}
    kind: dict[str, str] = {}                    # topic -> short message type name
    dup: dict[str, int] = {}
    counts: dict[str, int] = {}
    status, reason, steps_run, total = 'unknown', '', 0, 0
    online = None
    storey_rows: dict[int, tuple] = {}
    reference = None
    signal_names: tuple[str, ...] | None = None
    diagnostics: dict[str, dict[int, tuple]] = {}   # topic -> step -> the command's diagnostics
    legacy = False
    run_id = ''
    foreign: dict[str, int] = {}                  # run id -> the plant's last count of foreign messages
    try:
        # The bag's own message definitions: a bag recorded before a message gained a field stays readable.
        reader = AnyReader([path], default_typestore=store)
        reader.open()
    except Exception as err:        # rosbags raises several types for unreadable bags
        from metrics.recovery import truncated
        if truncated(path):
            raise BagError(f'{path}: the bag is cut short ({err}): a recorder that was killed, a copy cut short '
                           f'or a disk that filled; rebuild it from its complete chunks with: shake-table recover '
                           f'{path}') from err
        raise BagError(f'{path}: cannot open bag: {err}') from err
    try:
        for conn in reader.connections:          # a per-step topic recorded without a single message is empty
            package, _, name = conn.msgtype.partition('/msg/')
            if package == MSG_PACKAGE:
                kind[conn.topic] = name
                if name in _FIELDS:
                    raw.setdefault(conn.topic, {})
                    topic_of[name] = conn.topic
        for conn, _t, data in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            name = kind.get(conn.topic, '')
            msg = reader.deserialize(data, conn.msgtype)
            if conn.msgtype == 'diagnostic_msgs/msg/DiagnosticArray':
                for st in msg.status:
                    values = {kv.key: kv.value for kv in st.values}
                    # the recorder's count, written last: every topic's messages of other runs it ignored
                    if st.name == 'recorder: foreign messages' and 'foreign_messages' in values:
                        foreign[values.get('run_id', '')] = int(values['foreign_messages'])
                continue
            if name in _FIELDS:
                rows = raw[conn.topic]
                if msg.step in rows:
                    dup[conn.topic] = dup.get(conn.topic, 0) + 1
                    continue
                stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                rows[int(msg.step)] = (stamp,) + tuple(float(getattr(msg, f, 0.0)) for f in _FIELDS[name])
                if name == 'ControllerCommand':
                    if hasattr(msg, 'diagnostics'):
                        values = tuple(float(v) for v in msg.diagnostics)
                    else:
                        legacy = True
                        values = tuple(float(getattr(msg, f, 0.0)) for f in _LEGACY_COMMAND)
                    diagnostics.setdefault(conn.topic, {})[int(msg.step)] = values
            elif name == 'ExperimentStatus':
                run_id = msg.run_id
                if msg.state >= 2 or status == 'unknown':
                    status = STATUS_NAMES.get(int(msg.state), str(msg.state))
                    reason = msg.reason
                    steps_run = int(msg.step)
                total = int(msg.total_steps)
            elif name == 'StoreyResponse':
                storey_rows.setdefault(int(msg.step), (tuple(msg.drift), tuple(msg.shear),
                                                       tuple(msg.floor_acceleration)))
            elif name == 'ExperimentReference':
                reference = np.asarray(msg.acceleration, dtype=float)
            elif name == 'ControllerSignals' and signal_names is None:
                signal_names = tuple(msg.names)
            elif name == 'Score':
                online = {'S_t': float(msg.s_t), 'S_f': float(msg.s_f), 'samples': int(msg.samples),
                          'controller': msg.controller}
    finally:
        reader.close()
    topics = {}
    for topic, rows in raw.items():
        n = max(rows) + 1 if rows else 0
        fields = _FIELDS[kind[topic]]
        table = np.full((n, 1 + len(fields)), np.nan)
        for step, values in rows.items():
            table[step] = values
        topics[topic] = TopicData(steps=np.arange(n), stamps=table[:, 0],
                                  fields={f: table[:, i + 1] for i, f in enumerate(fields)},
                                  duplicates=dup.get(topic, 0))
    names = _LEGACY_COMMAND if legacy else (signal_names or ())
    for topic, rows in diagnostics.items():        # each diagnostic a field of the commands (NaN where missing)
        data = topics[topic]
        for i, diag in enumerate(names):
            if diag in data.fields:
                continue                            # a diagnostic named like a field of the message: not kept
            values = np.full(data.steps.size, np.nan)
            for step, row in rows.items():
                if i < len(row):
                    values[step] = row[i]
            data.fields[diag] = values
    storeys = None
    if storey_rows:
        order = sorted(storey_rows)
        storeys = StoreyData(np.array(order), *(np.array([storey_rows[k][i] for k in order]) for i in range(3)))
    run = RunData(path=path, topics=topics, status=status, reason=reason, steps_run=steps_run, total_steps=total,
                  online_score=online, message_counts=counts, topic_of=topic_of, storeys=storeys,
                  reference=reference, legacy_commands=legacy, foreign_messages=foreign.get(run_id),
                  diagnostic_names=tuple(n for n in names if n not in _FIELDS['ControllerCommand']))
    if status not in ('finished', 'aborted', 'stopping') and run.state is not None:
        # No end status (a recovered bag of a killed recorder): the run is the gap-free prefix of the states.
        missing = np.flatnonzero(np.isnan(run.state.stamps))
        run.steps_run = int(missing[0]) if missing.size else int(run.state.steps.size)
        run.reason = ''
    return run


def _padded(values: np.ndarray, n: int) -> np.ndarray:
    """``values`` cut or NaN-padded to ``n`` steps."""
    if values.size >= n:
        return values[:n]
    return np.concatenate([values, np.full(n - values.size, np.nan)])


def _percentile_ms(values: np.ndarray, q: float) -> float | None:
    return float(np.percentile(values, q) * 1e3) if values.size else None


def summarize(run: RunData, dt: float = 0.001) -> dict:
    """The summary.json of a run: scores recomputed from the bag, steps, late steps, losses, periods.

    Every per-step topic must hold every step the run took (``steps``: the states before an interlock, and their
    answers). A run that *finished* with a message missing is ``incomplete``, with the count per topic; the scores
    are then those of :func:`metrics.scores.score_present` - S_t over every step that has its data, no S_f -
    never those of the steps before the first gap.
    """
    out: dict = {'status': run.status, 'reason': run.reason, 'steps': run.steps_run,
                 'total_steps': run.total_steps}
    lost = {}
    for topic, data in run.topics.items():
        present = int(np.count_nonzero(~np.isnan(data.stamps[:run.steps_run])))
        lost[topic] = run.steps_run - present
    out['lost_messages'] = int(sum(lost.values()))
    out['lost_by_topic'] = lost
    if run.status == 'finished' and out['lost_messages']:
        missing = ', '.join(f'{topic} {n}' for topic, n in lost.items() if n)
        out['status'] = 'incomplete'
        out['reason'] = (f'the bag misses {out["lost_messages"]} messages of the {run.steps_run} steps run '
                         f'({missing}); S_t is scored on the steps that have their data, S_f not at all')
    out.update({'S_t': None, 'S_f': None, 'scored_steps': 0})   # nothing to score: no step, or identification
    n = run.steps_run
    ref = run.reference_of(n) if n > 0 and run.state is not None else None
    if ref is not None:
        acc = _padded(run.state.fields['acceleration'], n)
        present = ~np.isnan(ref) & ~np.isnan(acc)
        if np.any(ref[present] != 0.0):
            try:
                s = score_present(np.nan_to_num(ref), np.nan_to_num(acc), present, dt)
            except SignalMismatchError as err:      # a run aborted within its first steps is too short for S_f
                out['score_error'] = str(err)
            else:
                out.update({'S_t': s.s_t, 'S_f': s.s_f, 'scored_steps': s.samples})
    out['online_score'] = run.online_score
    if run.state is not None:                # the ramp to neutral after a trip: the interlock's own states
        flags = run.state.fields['interlocked']
        out['ramp_steps'] = int(np.count_nonzero(flags[run.steps_run:] == 1.0)) if flags.size > run.steps_run else 0
    out['duplicate_messages'] = int(sum(d.duplicates for d in run.topics.values()))
    out['foreign_messages'] = run.foreign_messages
    state = run.state
    if state is not None and run.steps_run > 1:
        late = state.fields['late_answers'][:run.steps_run]
        out['late_steps'] = int(np.count_nonzero(late > 0))
        out['answered_within_tick'] = float(np.mean(late[1:] == 0)) if run.steps_run > 1 else None
        stamps = state.stamps[:run.steps_run]
        periods = np.diff(stamps[~np.isnan(stamps)])
        out['period_p50_ms'] = _percentile_ms(periods, 50)
        out['period_p99_ms'] = _percentile_ms(periods, 99)
        out['period_max_ms'] = float(periods.max() * 1e3) if periods.size else None
        out['periods_over_2ms'] = int(np.count_nonzero(periods > 0.002))
        span = stamps[~np.isnan(stamps)]
        out['mean_rate_hz'] = ((span.size - 1) / (span[-1] - span[0])) if span.size > 1 and span[-1] > span[0] \
            else None
        for answers, name in ((run.command, 'controller'), (run.disturbance, 'structure')):
            if answers is not None:
                ans = answers.stamps[:run.steps_run]
                m = min(ans.size, stamps.size)
                lat = (ans[:m] - stamps[:m])[~np.isnan(ans[:m] - stamps[:m])]
                # An answer comes after its state: one stamped more than a second before it carries no time of
                # its own (a node that leaves header.stamp at 0, or stamps it with another clock).
                unstamped = int(np.count_nonzero(lat < -1.0))
                if unstamped:
                    out.setdefault('warnings', []).append(
                        f'{unstamped} of {lat.size} answers of the {name} carry no time of their own (header.stamp '
                        f'unset, or of another clock): its hop is not reported (docs/controllers.md, "Your own node")')
                    out.update({f'hop_{name}_p50_ms': None, f'hop_{name}_p99_ms': None, f'hop_{name}_max_ms': None})
                    continue
                if lat.size:
                    out[f'hop_{name}_p50_ms'] = _percentile_ms(lat, 50)
                    out[f'hop_{name}_p99_ms'] = _percentile_ms(lat, 99)
                    out[f'hop_{name}_max_ms'] = float(lat.max() * 1e3)
        out['periods_over_1_5ms'] = int(np.count_nonzero(periods > 0.0015))
        for key in ('S_t', 'S_f'):
            if out[key] is not None and not math.isfinite(out[key]):
                out[key] = None
    else:
        out.update({'late_steps': 0, 'answered_within_tick': None, 'period_p50_ms': None,
                    'period_p99_ms': None, 'mean_rate_hz': None})
    return out


def tracking_criteria(reference: np.ndarray, response: np.ndarray, dt: float) -> dict:
    """Evaluation criteria of the RTHS benchmark literature, next to S_t / S_f.

    Returns the delay estimate (lag of the cross-correlation peak, positive when the table lags) [ms], the
    normalised RMS error ``rms(y - r) / rms(r)`` [%] and the normalised peak error
    ``(max|y| - max|r|) / max|r|`` [%].
    """
    r = reference - reference.mean()
    y = response - response.mean()
    max_lag = min(r.size - 1, int(round(0.1 / dt)))
    corr = correlate(y, r, mode='full')              # by FFT: O(n log n), where np.correlate is O(n^2)
    lags = correlation_lags(y.size, r.size, mode='full')
    near = np.abs(lags) <= max_lag
    lag = int(lags[near][np.argmax(corr[near])])
    rms_r = float(np.sqrt(np.mean(reference**2)))
    peak_r = float(np.max(np.abs(reference)))
    return {
        'delay_estimate_ms': lag * dt * 1e3,
        'normalized_rms_error_pct': 100.0 * float(np.sqrt(np.mean((response - reference) ** 2))) / rms_r,
        'normalized_peak_error_pct': 100.0 * (float(np.max(np.abs(response))) - peak_r) / peak_r,
    }


def _title(run_dir: Path, s: dict) -> str:
    case = ''
    params = run_dir / 'params.yaml'
    if params.is_file():
        import yaml
        p = yaml.safe_load(params.read_text()) or {}
        plant = p.get('table_plant', {}).get('ros__parameters', {})
        ctrl = p.get('nsbc_controller', {}).get('ros__parameters', {})
        scorer = p.get('scorer', {}).get('ros__parameters', {})
        structure = (p.get('numerical_structure') or p.get('table_plant', {})).get('ros__parameters', {})
        record = Path(ctrl.get('record') or 'built-in synthetic').name
        # a structure file is the structure; its ``structure`` parameter is the unused SDOF default then
        model = structure.get('structure_model') or ''
        what = Path(model).name if model else structure.get('structure', '')
        # the scorer's ``controller`` is the controller's name as the launcher displays it (NSBC, my_controller)
        case = (f"{plant.get('mode', '?')} {what} {scorer.get('controller') or ctrl.get('controller', '')} "
                f"{100 * float(ctrl.get('amplitude', 1.0)):g} % {record} - ")
    parts = [f"{name} {s[name]:.2f} %" for name in ('S_f', 'S_t') if s.get(name) is not None]
    return case + (' / '.join(parts) if parts else 'not scored')


def analyze_bag(bag: str | Path, out_dir: str | Path, dt: float = 0.001, figures: bool = True) -> dict:
    """Analyse one run from its bag: ``analysis.json``, ``signals.csv`` and the PNG figures in ``out_dir``.

    A run that did not finish (aborted, or a bag cut short) is analysed up to its last complete step, with a
    warning in the result. ``figures=False`` leaves the PNG figures out (``result['figures']`` is then empty): the
    numbers of many bags without the second or so that drawing takes per bag.
    """
    from metrics.plots import write_diagnostics_figure, write_figures, write_ramp_figure, write_storey_figures
    bag = Path(bag)
    out = Path(out_dir)
    run = read_run(bag)                # a bag that cannot be read leaves no output behind
    s = summarize(run, dt)
    warnings = []
    n = run.complete_steps()
    if run.status != 'finished':
        warnings.append(f'run status is {run.status!r} ({run.reason or "no reason recorded"}): analysed up to '
                        f'step {n}')
    if n == 0:
        raise BagError(f'{bag}: no step has both a table state and a controller command')
    out.mkdir(parents=True, exist_ok=True)
    state = run.state.fields
    cmd = run.command.fields

    def applied(x: np.ndarray) -> np.ndarray:
        # The answer to state k is applied at step k + 1.
        return np.concatenate([[0.0], x[:n - 1]])

    reference = run.reference_of(n)
    signals = {'reference': reference if reference is not None else np.zeros(n),
               'acceleration': state['acceleration'][:n],
               'displacement': state['displacement'][:n], 'command': state['command'][:n],
               'feedforward': applied(cmd['feedforward']), 'feedback': applied(cmd['feedback'])}
    if 'nonlinear_signal' in cmd:             # NSBC's (a diagnostic), drawn as the paper does
        signals['nonlinear_signal'] = cmd['nonlinear_signal'][:n]
    if run.disturbance is not None:
        dist = run.disturbance.fields
        signals['drift'] = np.nan_to_num(dist['drift'][:n])
        signals['restoring_force'] = np.nan_to_num(dist['restoring_force'][:n])
    else:
        signals['drift'] = state['structure_drift'][:n]
        signals['restoring_force'] = state['structure_restoring_force'][:n]
    stamps = run.state.stamps[:n]
    periods = np.diff(stamps[~np.isnan(stamps)])
    timing = {'periods': periods, 'late_answers': state['late_answers'][:n],
              'p50_ms': _percentile_ms(periods, 50), 'p99_ms': _percentile_ms(periods, 99)}
    result = dict(s)
    result['warnings'] = warnings
    result['tracking'] = tracking_criteria(signals['reference'], signals['acceleration'], dt)
    # the benchmark's J1-J3 (metrics.tracking: J1 refined between samples), so a report and a scorecard give the
    # same figures at the same resolution
    from metrics.tracking import tracking_criteria as rths_criteria
    j = rths_criteria(signals['reference'], signals['acceleration'], dt)
    result.update({'J1_delay_ms': j.delay_ms, 'J2_rms_error_pct': j.rms_error_pct, 'J3_peak_error_pct': j.peak_error_pct})
    online = run.online_score
    if online is not None and s.get('S_t') is not None and math.isfinite(online['S_t']):
        # S_f is None for an incomplete bag (a spectrum needs every sample): no difference to give
        result['online_minus_bag'] = {
            'S_t': online['S_t'] - s['S_t'],
            'S_f': online['S_f'] - s['S_f'] if s.get('S_f') is not None and online.get('S_f') is not None else None}
    title = _title(bag.parent, s)
    result['figures'] = [p.name for p in write_figures(signals, dt, title, out, timing)] if figures else []
    diagnostics = {name: _padded(cmd[name], n) for name in run.diagnostic_names if name in cmd}
    result['diagnostics'] = list(diagnostics)
    if figures:
        result['figures'] += [p.name for p in write_diagnostics_figure(diagnostics, dt, title, out)]
    ramp = s.get('ramp_steps') or 0
    if figures and ramp:                     # an aborted run: the ramp after the trip, which the scores leave out
        total = run.steps_run + ramp
        w = _padded(state['command'], total) + _padded(state['disturbance'], total)
        result['figures'] += [p.name for p in write_ramp_figure(_padded(state['displacement'], total), w,
                                                                run.steps_run, dt, title, out)]
    if run.storeys is not None and run.storeys.steps.size:
        st = run.storeys
        keep = st.steps < n
        result['storeys'] = {'count': st.storeys, 'samples': int(np.count_nonzero(keep)),
                             'every_steps': int(st.steps[1] - st.steps[0]) if st.steps.size > 1 else 1,
                             'peak_drift_m': np.max(np.abs(st.drift[keep]), axis=0).tolist(),
                             'peak_shear_N': np.max(np.abs(st.shear[keep]), axis=0).tolist()}
        if figures:
            result['figures'] += [p.name for p in write_storey_figures(st.steps[keep], st.drift[keep],
                                                                       st.shear[keep], title, out)]
    header = (['step', 'time_s'] + [f'{name}_{SIGNAL_UNITS[name]}' for name in signals]
              + [f'diagnostic_{name}' for name in diagnostics if name not in signals])
    table = np.column_stack([np.arange(n), np.arange(n) * dt] + [signals[k] for k in signals]
                            + [values for name, values in diagnostics.items() if name not in signals])
    np.savetxt(out / 'signals.csv', table, delimiter=',', header=','.join(header), comments='', fmt='%.9g')
    (out / 'analysis.json').write_text(strict_json.dumps(result, indent=2))
    return result
