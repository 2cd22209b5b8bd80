"""The live view (docs/live.md): a plain Foxglove WebSocket client against a running ``--live`` graph."""

from __future__ import annotations

import json
import socket

import numpy as np
import pytest

from fault_nodes import assert_finished_or_watchdog
from metrics.analysis import read_run
from metrics.bag import project_typestore
from metrics.live_client import LiveClient
from shake_table_experiment.case import Case
from shake_table_launch.launch import run_graph

pytest.importorskip('rclpy')

#: The topics the live view serves (issue 18) and their message types.
SERVED = {'/table/state': 'shake_table_msgs/msg/TableState',
          '/controller/command': 'shake_table_msgs/msg/ControllerCommand',
          '/structure/disturbance': 'shake_table_msgs/msg/StructureDisturbance',
          '/experiment/status': 'shake_table_msgs/msg/ExperimentStatus',
          '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
          '/metrics/score': 'shake_table_msgs/msg/Score'}
PER_STEP = {'/table/state': 'acceleration', '/controller/command': 'command', '/structure/disturbance': 'force'}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.mark.parametrize('clock,launch,seconds', [
    pytest.param('lockstep', 'grouped', 4.0, marks=pytest.mark.graph, id='lockstep-from-the-recorder'),
    pytest.param('lockstep', 'processes', 12.0, marks=pytest.mark.graph, id='lockstep-own-subscriptions'),
    pytest.param('wall', 'grouped', 4.0, marks=pytest.mark.wallclock, id='wall-from-the-recorder')])
def test_a_plain_websocket_client_gets_the_runs_messages_as_the_bag_holds_them(tmp_path, clock, launch, seconds):
    """Grouped, the live node takes the messages from the recorder of its process; one process per node, it
    subscribes itself once the run is running - nothing waits for it (docs/live.md) - so it serves the run from
    then on: 12 s of reference, because a 4 s lockstep run, paced by a recorder and scorer that the busy machine no
    longer starves (nice -5), can end before those subscriptions are matched."""
    port = free_port()
    client = LiveClient(port)
    outcome = run_graph(Case(mode='nde', window=(0.0, seconds), amplitude=0.5), tmp_path / 'run', clock=clock,
                        launch=launch, live=port)
    got = client.wait_closed(15.0)
    if clock == 'wall':             # a stall of the machine may end it through the watchdog: what was served is checked
        finished = assert_finished_or_watchdog(outcome.summary, outcome.out_dir / 'bag')
    else:
        assert outcome.summary['status'] == 'finished', outcome.summary
        finished = True
    assert got.server_info is not None and got.server_info['op'] == 'serverInfo'
    channels = got.by_topic()
    for topic, typename in SERVED.items():
        ch = channels[topic]
        assert (ch['encoding'], ch['schemaEncoding'], ch['schemaName']) == ('cdr', 'ros2msg', typename), ch
    assert channels['/table/state']['schema'].startswith('uint32 run\nstd_msgs/Header header\nuint64 step')
    assert 'MSG: builtin_interfaces/Time' in channels['/table/state']['schema']
    store = project_typestore()
    run = read_run(outcome.out_dir / 'bag')
    served_steps = {topic: np.array([store.deserialize_cdr(raw, SERVED[topic]).step for _, raw in got.messages[topic]])
                    for topic in PER_STEP}
    # where each topic's served steps jump (for the message: a gap in one topic is a subscription that fell more
    # than its writer's 1000-deep history behind; in all three at once, the client's backlog of 4096)
    gaps = {topic: [(int(s[i]), int(s[i + 1])) for i in np.flatnonzero(np.diff(s) != 1)][:5]
            for topic, s in served_steps.items()}
    for topic, field in PER_STEP.items():
        payloads = got.messages[topic]
        assert len(payloads) > (1000 if finished else 0), (topic, len(payloads))
        msgs = [store.deserialize_cdr(raw, SERVED[topic]) for _, raw in payloads]
        steps = served_steps[topic]
        assert np.all(np.diff(steps) == 1), (topic, gaps)          # in order, none missing once subscribed
        values = np.array([getattr(m, field) for m in msgs])
        np.testing.assert_array_equal(values, run.topics[topic].fields[field][steps])
    status = [store.deserialize_cdr(raw, SERVED['/experiment/status']) for _, raw in got.messages['/experiment/status']]
    assert status[-1].state == (2 if finished else 3)          # FINISHED or ABORTED, as the bag's
    scores = [json.loads(raw) for _, raw in got.messages['/live/scores']]
    assert scores and all(0.0 <= s['S_t'] <= 100.0 for s in scores)
    hysteresis = [json.loads(raw) for _, raw in got.messages['/live/hysteresis']]
    assert {'drift', 'restoring_force', 'step'} <= set(hysteresis[0])
    drift = run.topics['/structure/disturbance'].fields['drift']
    force = run.topics['/structure/disturbance'].fields['restoring_force']
    assert all(h['drift'] == drift[h['step']] for h in hysteresis)
    # every hysteresis_every (10) steps of those served, none missing: from the first disturbance the view took
    # (one process per node it subscribes once the run is running, so a fast lockstep run is under way by then)
    served = [store.deserialize_cdr(raw, SERVED['/structure/disturbance']).step
              for _, raw in got.messages['/structure/disturbance']]
    expected = [k for k in range(served[0], served[-1] + 1) if k % 10 == 0 and (drift[k] or force[k])]
    assert [h['step'] for h in hysteresis] == expected
    assert len(hysteresis) > (100 if finished else 0), 'as many as the > 1000 per-step messages above ask for'


@pytest.mark.unit
def test_the_foxglove_layout_plots_fields_that_the_live_view_serves():
    """Every path of config/foxglove/nde.json names a served topic and a field of its message (or JSON schema)."""
    from conftest import ROOT
    from metrics import live
    layout = json.loads((ROOT / 'src' / 'shake_table_bringup' / 'config' / 'foxglove' / 'nde.json').read_text())
    store = project_typestore()
    derived = {live.SCORES_TOPIC: live._SCORES_SCHEMA, live.HYSTERESIS_TOPIC: live._HYSTERESIS_SCHEMA,
               live.TRACKING_TOPIC: live._TRACKING_SCHEMA}
    paths = []
    for panel, cfg in layout['configById'].items():
        paths += [p['value'] for p in cfg.get('paths', [])]
        if 'xAxisPath' in cfg:
            paths.append(cfg['xAxisPath']['value'])
        if 'topicPath' in cfg:
            assert cfg['topicPath'] in SERVED, panel
    assert len(paths) >= 10
    for path in paths:
        topic, _, field = path.partition('.')
        field = field.split('[')[0]                    # an element of an array field: diagnostics[1]
        if topic in derived:
            assert field in derived[topic]['properties'], path
        else:
            assert field in store.types[SERVED[topic]].__dataclass_fields__, path

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node['first']) + leaves(node['second'])
    assert sorted(leaves(layout['layout'])) == sorted(layout['configById'])      # every panel placed once


@pytest.mark.wallclock
def test_a_client_that_stops_reading_for_10_s_changes_nothing_in_the_run(tmp_path):
    """Wall clock, 14 s, a client that reads nothing for 10 s after its first 100 messages: the run loses no
    message (or a stall of the machine ends it through the watchdog - the live view's own stall never does: the
    view serves from the recorder's process, and what the client does not read is dropped, not waited for). The
    client loses messages (its queue of 4096 overflows) and reads again afterwards. What the client costs the
    loop's timing is bench/'s to measure, not a test's."""
    case = Case(mode='nde', window=(0.0, 14.0), amplitude=0.5)
    port = free_port()
    client = LiveClient(port, pause_after=100, pause_s=10.0, receive_buffer=4096)
    outcome = run_graph(case, tmp_path / 'stalled', clock='wall', launch='grouped', live=port)
    got = client.wait_closed(30.0)
    if not assert_finished_or_watchdog(outcome.summary, outcome.out_dir / 'bag'):
        assert 'recorder' not in outcome.summary['reason'], 'the client\'s stall reached the recorder'
        return
    states = got.messages['/table/state']
    store = project_typestore()
    steps = np.array([store.deserialize_cdr(raw, SERVED['/table/state']).step for _, raw in states])
    gap = int(np.max(np.diff(steps)))
    # it lost messages while it did not read (what its queue of 4096 and the sockets' buffers could not hold) ...
    assert 100 < len(states) < 14000 and gap > 1, (len(states), gap)
    assert steps[-1] > 13000, steps[-1]                          # ... and it read again until the end
