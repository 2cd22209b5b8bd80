"""Post-analysis from bags: recomputed scores, tracking criteria, CSV and figures; truncated runs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from metrics.analysis import analyze_bag, read_run, summarize, tracking_criteria
from metrics.bag import MSG_PACKAGE, project_typestore
from metrics.scores import score

DT = 0.001
RUN = 7
#: ControllerCommand as bags of the versions before the controller's diagnostics hold it (the run's reference and
#: NSBC's signals in every command): such a bag keeps this definition, and must still analyse.
LEGACY_CONTROLLER_COMMAND = """
uint32 run
std_msgs/Header header
uint64 step
float64 command
float64 reference_acceleration
float64 feedforward
float64 feedback
float64 model_acceleration
float64 nonlinear_signal
float64 next_feedforward
float64 measured_acceleration
"""


def legacy_typestore():
    """The project's typestore with ControllerCommand as it was before the diagnostics."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from metrics.bag import MESSAGE_TYPES, find_msg_dir
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for name in MESSAGE_TYPES:
        text = LEGACY_CONTROLLER_COMMAND if name == 'ControllerCommand' else (find_msg_dir() / f'{name}.msg').read_text()
        types.update(get_types_from_msg(text, f'{MSG_PACKAGE}/msg/{name}'))
    store.register(types)
    return store


def write_bag(path, n_steps: int, total: int, finished: bool, with_score: bool = False, drop=(),
              legacy: bool = False, echoed: float | None = None, unstamped_answers: bool = False, ramp: int = 0):
    """A tiny bag of a run, written with rosbags alone: a 2 Hz reference and a 5 % scaled response; the table
    states of the steps in ``drop`` are left out (lost). The bag holds the run's reference (ExperimentReference) and
    the NSBC diagnostics' names (ControllerSignals); a ``legacy`` bag is one of the versions before either: its
    commands echo the reference (``echoed`` instead, when given) and carry NSBC's signals as fields.
    ``unstamped_answers``: the commands' header.stamp left at 0 (a node that does not stamp its answers).
    ``ramp``: the run aborted after ``n_steps``; that many states of the interlock's ramp to neutral follow."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    store = legacy_typestore() if legacy else project_typestore()
    t = np.arange(n_steps) * DT
    ref = np.sin(2 * np.pi * 2.0 * t) * np.minimum(1.0, t)
    acc = 0.95 * ref
    T = store.types
    stamp = lambda k: T['builtin_interfaces/msg/Time'](sec=k // 1000, nanosec=(k % 1000) * 1_000_000)  # noqa
    header = lambda k: T['std_msgs/msg/Header'](stamp=stamp(k), frame_id='table')  # noqa
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {name: w.add_connection(topic, f'{MSG_PACKAGE}/msg/{name}', typestore=store)
                 for topic, name in (('/table/state', 'TableState'), ('/controller/command', 'ControllerCommand'),
                                     ('/experiment/status', 'ExperimentStatus'), ('/metrics/score', 'Score'))
                 + ((('/experiment/reference', 'ExperimentReference'),
                     ('/controller/signals', 'ControllerSignals')) if not legacy else ())}

        def put(name, msg, k):
            w.write(conns[name], 1_000_000 * (k + 1), store.serialize_cdr(msg, f'{MSG_PACKAGE}/msg/{name}'))
        if not legacy:
            put('ExperimentReference', T[f'{MSG_PACKAGE}/msg/ExperimentReference'](
                run=RUN, source='tiny', dt=DT, acceleration=ref), -1)
            put('ControllerSignals', T[f'{MSG_PACKAGE}/msg/ControllerSignals'](
                run=RUN, controller='nsbc', names=['model_acceleration', 'nonlinear_signal']), -1)
        put('ExperimentStatus', T[f'{MSG_PACKAGE}/msg/ExperimentStatus'](
            run=RUN, run_id='tiny', header=header(0), state=1, reason='', step=0, total_steps=total), 0)
        for k in range(n_steps):
            if k in drop:
                pass
            else:
                put('TableState', T[f'{MSG_PACKAGE}/msg/TableState'](
                    run=RUN, header=header(k), step=k, displacement=0.0, acceleration=acc[k], command=0.0,
                    disturbance=0.0, structure_force=0.0, structure_drift=0.001 * ref[k],
                    structure_restoring_force=37.18 * ref[k], late_answers=0, interlocked=False), k)
            if legacy:
                put('ControllerCommand', T[f'{MSG_PACKAGE}/msg/ControllerCommand'](
                    run=RUN, header=header(k), step=k, command=0.0,
                    reference_acceleration=ref[k] if echoed is None else echoed, feedforward=0.0,
                    feedback=0.0, model_acceleration=acc[k] - 0.01, nonlinear_signal=0.01, next_feedforward=0.0,
                    measured_acceleration=acc[k]), k)
            else:
                put('ControllerCommand', T[f'{MSG_PACKAGE}/msg/ControllerCommand'](
                    run=RUN, header=T['std_msgs/msg/Header'](stamp=stamp(0), frame_id='controller')
                    if unstamped_answers else header(k), step=k, command=0.0, feedforward=0.0, feedback=0.0,
                    next_feedforward=0.0, diagnostics=np.array([acc[k] - 0.01, 0.01])), k)
        for k in range(n_steps, n_steps + ramp):
            u = 0.01 * 0.5 * (1.0 + np.cos(np.pi * (k - n_steps + 1) / ramp))
            put('TableState', T[f'{MSG_PACKAGE}/msg/TableState'](
                run=RUN, header=header(k), step=k, displacement=u, acceleration=0.0, command=u,
                disturbance=0.0, structure_force=0.0, structure_drift=0.0, structure_restoring_force=0.0,
                late_answers=0, interlocked=True), k)
        if ramp:
            put('ExperimentStatus', T[f'{MSG_PACKAGE}/msg/ExperimentStatus'](
                run=RUN, run_id='tiny', header=header(n_steps + ramp), state=3, reason='limit_command tripped',
                step=n_steps, total_steps=total), n_steps + ramp)
        elif finished:
            put('ExperimentStatus', T[f'{MSG_PACKAGE}/msg/ExperimentStatus'](
                run=RUN, run_id='tiny', header=header(n_steps), state=2, reason='reference exhausted', step=n_steps,
                total_steps=total),
                n_steps)
        if with_score:
            s = score(ref, acc, DT)
            put('Score', T[f'{MSG_PACKAGE}/msg/Score'](run=RUN, header=header(n_steps), s_t=s.s_t, s_f=s.s_f,
                                                      samples=n_steps, controller='nsbc'), n_steps)
    return ref, acc


@pytest.mark.unit
def test_analysis_of_a_tiny_bag_matches_the_metrics_core(tmp_path):
    ref, acc = write_bag(tmp_path / 'bag', 3000, 3000, finished=True, with_score=True)
    result = analyze_bag(tmp_path / 'bag', tmp_path / 'out')
    expected = score(ref, acc, DT)
    assert result['S_t'] == pytest.approx(expected.s_t, abs=1e-9)
    assert result['S_f'] == pytest.approx(expected.s_f, abs=1e-9)
    assert abs(result['online_minus_bag']['S_t']) < 1e-6
    assert result['warnings'] == []
    assert result['lost_messages'] == 0
    for name in ('acceleration.png', 'spectrum.png', 'hysteresis.png', 'command.png', 'nonlinear_signal.png',
                 'timing.png'):
        assert (tmp_path / 'out' / name).stat().st_size > 10_000, name
    csv = np.loadtxt(tmp_path / 'out' / 'signals.csv', delimiter=',', skiprows=1)
    assert csv.shape[0] == 3000
    assert json.loads((tmp_path / 'out' / 'analysis.json').read_text())['scored_steps'] == 3000


@pytest.mark.unit
@pytest.mark.parametrize('legacy', [False, True], ids=['this-version', 'older-bag-echoed-reference'])
def test_a_bag_is_scored_against_the_runs_own_reference(tmp_path, legacy):
    """The recorder's reference (ExperimentReference) is what a bag is scored against; a bag of an earlier
    version, without it, is scored against the reference its commands echoed, and its NSBC signals (fields of
    the commands then) are read as the diagnostics they are now."""
    ref, acc = write_bag(tmp_path / 'bag', 3000, 3000, finished=True, legacy=legacy)
    expected = score(ref, acc, DT)
    run = read_run(tmp_path / 'bag')
    assert (run.reference is not None) == (not legacy) and run.legacy_commands == legacy
    assert {'model_acceleration', 'nonlinear_signal'} <= set(run.diagnostic_names)
    np.testing.assert_allclose(run.command.fields['nonlinear_signal'], 0.01)
    np.testing.assert_allclose(run.command.fields['model_acceleration'], acc - 0.01)
    s = summarize(run, DT)
    assert s['S_t'] == pytest.approx(expected.s_t, abs=1e-9) and s['S_f'] == pytest.approx(expected.s_f, abs=1e-9)
    result = analyze_bag(tmp_path / 'bag', tmp_path / 'out')
    csv = np.loadtxt(tmp_path / 'out' / 'signals.csv', delimiter=',', skiprows=1)
    np.testing.assert_allclose(csv[:, 2], ref, rtol=1e-8, atol=1e-12)
    assert result['S_t'] == pytest.approx(expected.s_t, abs=1e-9)
    assert 'nonlinear_signal.png' in result['figures'] and 'diagnostics.png' in result['figures']
    assert (tmp_path / 'out' / 'diagnostics.png').stat().st_size > 10_000


@pytest.mark.unit
def test_truncated_run_is_analysed_up_to_its_last_message_with_a_warning(tmp_path):
    write_bag(tmp_path / 'bag', 1200, 5000, finished=False)
    result = analyze_bag(tmp_path / 'bag', tmp_path / 'out', figures=False)
    assert result['scored_steps'] == 1200 and result['figures'] == []
    assert not list((tmp_path / 'out').glob('*.png')) and (tmp_path / 'out' / 'signals.csv').is_file()
    assert any("status is 'running'" in w for w in result['warnings'])


@pytest.mark.unit
def test_answers_without_a_stamp_give_no_hop_and_a_warning(tmp_path):
    """A node that leaves header.stamp at 0 made summary.json report a hop of -1798129174624 ms."""
    write_bag(tmp_path / 'bag', 3000, 3000, finished=True, unstamped_answers=True)
    s = summarize(read_run(tmp_path / 'bag'))
    assert s['hop_controller_p50_ms'] is None and s['hop_controller_max_ms'] is None
    [warning] = s['warnings']
    assert 'answers of the controller carry no time of their own' in warning and 'header.stamp' in warning
    write_bag(tmp_path / 'stamped', 3000, 3000, finished=True)
    stamped = summarize(read_run(tmp_path / 'stamped'))
    assert stamped['hop_controller_p50_ms'] == 0.0 and 'warnings' not in stamped


@pytest.mark.unit
def test_an_aborted_run_has_its_ramp_counted_and_drawn(tmp_path):
    """The analysis stopped at the trip: the ramp after it was not drawn and the summary's ramp_steps was null."""
    write_bag(tmp_path / 'bag', 1500, 3000, finished=False, ramp=300)
    result = analyze_bag(tmp_path / 'bag', tmp_path / 'out')
    assert result['status'] == 'aborted' and result['steps'] == 1500 and result['ramp_steps'] == 300
    assert 'ramp.png' in result['figures'] and (tmp_path / 'out' / 'ramp.png').stat().st_size > 10_000
    write_bag(tmp_path / 'done', 1500, 1500, finished=True)
    assert summarize(read_run(tmp_path / 'done'))['ramp_steps'] == 0


@pytest.mark.unit
def test_analyze_prints_an_early_trips_scores_with_what_they_cover(tmp_path, capfd):
    """An early trip printed S_t over the quiet start of the record as if it were the test's."""
    from shake_table_bringup.cli import main
    write_bag(tmp_path / 'run' / 'bag', 1500, 3000, finished=False, ramp=100)
    assert main(['analyze', str(tmp_path / 'run')]) == 0
    out = capfd.readouterr().out
    assert 'of a run that aborted at step 1500 of 3000 (50 % of the reference): they score only the steps' in out


@pytest.mark.unit
def test_tracking_criteria_find_a_known_delay_and_error():
    t = np.arange(20000) * DT
    ref = np.sin(2 * np.pi * 1.5 * t)
    delayed = np.roll(ref, 7)
    tr = tracking_criteria(ref, delayed, DT)
    assert tr['delay_estimate_ms'] == pytest.approx(7.0)
    assert tracking_criteria(ref, 1.1 * ref, DT)['normalized_peak_error_pct'] == pytest.approx(10.0)
    assert tracking_criteria(ref, 1.1 * ref, DT)['normalized_rms_error_pct'] == pytest.approx(10.0)


@pytest.mark.graph
def test_analyze_command_on_a_graph_run(tmp_path, capfd):
    """The README flow: run the graph (lockstep, composed), then analyse its bag."""
    pytest.importorskip('rclpy')
    from shake_table_bringup.cli import main
    assert main(['run', '--clock', 'lockstep', '--launch', 'composed', '--window', '0', '4', '--amplitude', '0.5',
                 '--out', str(tmp_path / 'run')]) == 0
    assert main(['analyze', str(tmp_path / 'run' / 'bag'), '--out', str(tmp_path / 'an')]) == 0
    out = capfd.readouterr().out
    assert 'online scorer: same to 1e-6' in out
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    analysis = json.loads((tmp_path / 'an' / 'analysis.json').read_text())
    assert analysis['S_t'] == pytest.approx(summary['S_t'], abs=1e-9)
    assert (tmp_path / 'an' / 'hysteresis.png').stat().st_size > 10_000


@pytest.mark.unit
def test_analyze_missing_bag_is_a_clear_error(tmp_path, capfd):
    from shake_table_bringup.cli import main
    assert main(['analyze', str(tmp_path / 'nope'), '--out', str(tmp_path / 'o')]) == 2
    assert 'no such bag' in capfd.readouterr().err


@pytest.mark.unit
def test_a_run_aborted_in_its_first_steps_is_summarised_without_scores(tmp_path):
    """11 steps are too few for S_f: the summary says so instead of failing (an abort at step 11 did)."""
    write_bag(tmp_path / 'bag', 11, 3000, finished=False)
    s = summarize(read_run(tmp_path / 'bag'))
    assert s['S_t'] is None and s['S_f'] is None and 'no FFT bin' in s['score_error']
    assert s['steps'] == 11


@pytest.mark.unit
def test_a_finished_run_with_lost_messages_is_incomplete_and_never_scored_on_a_prefix(tmp_path):
    """Issue 14, case 3: 68 states lost early in the run. Before, the scores came from the 20 steps before the first
    gap, reported 'finished'."""
    from shake_table_launch.run_summary import run_exit_code
    lost = set(range(20, 88))
    ref, acc = write_bag(tmp_path / 'bag', 3000, 3000, finished=True, drop=lost)
    s = summarize(read_run(tmp_path / 'bag'), DT)
    assert s['status'] == 'incomplete'
    assert s['lost_by_topic'] == {'/table/state': 68, '/controller/command': 0}
    assert s['reason'].startswith('the bag misses 68 messages of the 3000 steps run (/table/state 68)')
    keep = np.array([k not in lost for k in range(3000)])
    assert s['scored_steps'] == 2932
    assert s['S_t'] == pytest.approx(score(ref[keep], acc[keep], DT).s_t, abs=1e-9)
    assert s['S_f'] is None, 'a spectrum needs every sample'
    assert run_exit_code(s, {'loop': 0, 'metrics': 0}, 'loop') == 8


@pytest.mark.unit
def test_the_plants_own_record_of_the_end_stands_in_for_a_status_the_recorder_never_heard(tmp_path):
    """A run whose nodes ended before DDS discovery delivered the plant's last status to the recorder (seen on a busy
    machine), or whose recorder died: summary.json takes the end from the plant's end_file."""
    from shake_table_launch.run_summary import END_FILE, summarize_run
    write_bag(tmp_path / 'bag', 1500, 5000, finished=False)
    assert summarize_run(tmp_path / 'bag', {'loop': 6})['status'] == 'aborted'          # without the file
    assert "the run ended in state 'running'" in summarize_run(tmp_path / 'bag', {'loop': 6})['reason']
    (tmp_path / END_FILE).write_text(json.dumps({'run_id': 'x', 'state': 'aborted', 'step': 1500, 'exit_code': 6,
                                                 'reason': 'SIGTERM received', 'late_steps': 0}))
    s = summarize_run(tmp_path / 'bag', {'loop': 6})
    assert (s['status'], s['reason'], s['steps']) == ('aborted', 'SIGTERM received', 1500)


@pytest.mark.graph
def test_analysis_reads_a_bag_in_a_process_where_rclpy_cannot_be_imported(tmp_path):
    """The README's promise: analysing a bag needs no ROS (here rclpy and every ROS message module fail to import)."""
    import subprocess
    import sys
    import textwrap
    write_bag(tmp_path / 'bag', 2000, 2000, finished=True, with_score=True)
    script = textwrap.dedent(f'''
        import sys
        class NoROS:
            def find_spec(self, name, path=None, target=None):
                if name.split('.')[0] in ('rclpy', 'rcl_interfaces', 'shake_table_msgs', 'diagnostic_msgs',
                                          'std_msgs', 'shake_table_graph'):
                    raise ImportError(f'{{name}} is not available in this test')
        sys.meta_path.insert(0, NoROS())
        from metrics.analysis import analyze_bag
        result = analyze_bag({str(tmp_path / 'bag')!r}, {str(tmp_path / 'out')!r})
        assert result['status'] == 'finished' and result['scored_steps'] == 2000, result
        assert not any(m.split('.')[0] in ('rclpy', 'shake_table_graph') for m in sys.modules)
        print('analysed without ROS')
    ''')
    proc = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and 'analysed without ROS' in proc.stdout, proc.stderr


@pytest.mark.unit
def test_analysis_finds_the_topics_by_message_type_not_by_name(tmp_path):
    """A bag recorded with remapped topics (``/rig2/table/state`` ...) reads the same."""
    write_bag(tmp_path / 'bag', 1500, 1500, finished=True)
    plain = read_run(tmp_path / 'bag')
    import shutil

    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    store = project_typestore()
    with Reader(tmp_path / 'bag') as reader, Writer(tmp_path / 'remapped', version=9,
                                                      storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {c.id: writer.add_connection('/rig2' + c.topic, c.msgtype, typestore=store)
                 for c in reader.connections}
        for conn, t, data in reader.messages():
            writer.write(conns[conn.id], t, data)
    remapped = read_run(tmp_path / 'remapped')
    shutil.rmtree(tmp_path / 'bag')
    assert remapped.topic_of['TableState'] == '/rig2/table/state'
    np.testing.assert_array_equal(remapped.state.fields['acceleration'], plain.state.fields['acceleration'])
    assert summarize(remapped, DT)['S_t'] == pytest.approx(summarize(plain, DT)['S_t'], abs=0.0)


@pytest.mark.unit
@pytest.mark.parametrize('shift', [-7, 0, 12, 100], ids=['leads-7', 'none', 'lags-12', 'lags-100'])
def test_the_delay_estimate_is_the_lag_of_the_direct_cross_correlation_peak(shift):
    """The FFT correlation finds the lag the direct O(n^2) correlation finds, either sign, up to the 0.1 s limit."""
    rng = np.random.default_rng(3)
    ref = np.convolve(rng.standard_normal(6000), np.ones(25) / 25, mode='same')
    response = np.roll(ref, shift)
    direct = np.correlate(response - response.mean(), ref - ref.mean(), mode='full')[6000 - 1 - 100:6000 + 100]
    assert tracking_criteria(ref, response, DT)['delay_estimate_ms'] == pytest.approx(
        float(np.argmax(direct) - 100), abs=1e-9)
    assert tracking_criteria(ref, response, DT)['delay_estimate_ms'] == pytest.approx(float(shift))


@pytest.mark.unit
def test_an_incomplete_run_is_analysed_without_s_f(tmp_path, capfd):
    """A bag that misses states has S_t on the steps that have their data and no S_f; the online scorer's S_f
    has nothing to be compared with (this raised TypeError)."""
    write_bag(tmp_path / 'bag', 3000, 3000, finished=True, with_score=True, drop=set(range(100, 140)))
    result = analyze_bag(tmp_path / 'bag', tmp_path / 'out', figures=False)     # the command below draws them
    assert result['S_f'] is None and result['S_t'] is not None
    assert result['online_minus_bag']['S_f'] is None
    from shake_table_bringup.cli import main
    assert main(['analyze', str(tmp_path / 'bag'), '--out', str(tmp_path / 'out2')]) == 0
    out = capfd.readouterr().out
    assert 'S_t = ' in out and 'S_f' in out


@pytest.mark.unit
def test_analyze_takes_the_run_directory_and_writes_beside_the_bag_by_default(tmp_path, capfd):
    """'analyze RUN' was refused with 'Expected metadata file ... does not exist', and --out was required."""
    from shake_table_bringup.cli import main
    write_bag(tmp_path / 'run' / 'bag', 1500, 1500, finished=True)
    assert main(['analyze', str(tmp_path / 'run')]) == 0
    assert (tmp_path / 'run' / 'analysis' / 'analysis.json').is_file()
    assert f"written   {tmp_path / 'run' / 'analysis'}/analysis.json" in capfd.readouterr().out


@pytest.mark.unit
def test_strict_json_writes_null_for_what_is_not_a_number():
    from metrics import strict_json
    text = strict_json.dumps({'S_t': float('nan'), 'S_f': float('inf'), 'peaks': np.array([1.0, np.nan]),
                              'steps': np.int64(1), 'nested': [{'x': -float('inf')}]})
    assert json.loads(text) == {'S_t': None, 'S_f': None, 'peaks': [1.0, None], 'steps': 1, 'nested': [{'x': None}]}
    assert 'NaN' not in text and 'Infinity' not in text
