"""The graph across two hosts: ``shake-table run`` on host b, nodes started by hand on host a, DDS discovery over
the link (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``). The hosts are network namespaces joined by a veth pair
(``hosts.TwoHosts``; root only, skipped with the reason otherwise): every message between them crosses the link as
UDP, as between two PCs (docs/network.md)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import LOCKSTEP_RUN, ROOT
from external_runs import external_controller, finish, printed_commands, start_node, start_run, wait_for_step
from fault_nodes import RunEndedFirst, assert_ramped_bag, ended_by_a_stall
from hosts import TwoHosts, unavailable
from metrics.analysis import read_run

pytest.importorskip('rclpy')

#: What each host's processes are given: discovery beyond loopback (scripts/env.sh defaults to LOCALHOST), by
#: multicast on the subnet or by the other host's address (docs/network.md).
DISCOVERY = {'subnet': lambda other: {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'},
             'static-peers': lambda other: {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': other}}
EXAMPLE_PLUGIN = ROOT / 'examples' / 'controllers' / 'displacement_tracking.py'
#: The least a run of 2000 steps sends from host a to host b: the structure's answers alone are ~2000 x 150 bytes.
LEAST_BYTES = 2000 * 100


@pytest.fixture
def two_hosts():
    reason = unavailable()
    if reason:
        pytest.skip(reason)
    with TwoHosts() as hosts:
        yield hosts


def _on(hosts: TwoHosts, host: str, discovery: str = 'subnet'):
    other = hosts.addresses['a' if host == 'b' else 'b']
    return lambda argv: hosts.command(host, argv, DISCOVERY[discovery](other))


def _offline(controller: str) -> dict:
    """The offline simulation of the default case's first 2 s in NDE with ``controller``."""
    out = subprocess.run([str(ROOT / 'scripts' / 'shake-table'), 'simulate', '--mode', 'nde', '--controller',
                          controller, '--duration', LOCKSTEP_RUN[-1], '--json'], capture_output=True, text=True,
                         timeout=120, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.mark.graph
def test_a_structure_on_another_host_gives_the_plain_runs_numbers(tmp_path, two_hosts, plain_lockstep_run) -> None:
    """Found by multicast on the link (SUBNET); the next test finds the other host by its address instead."""
    out = tmp_path / 'run'
    run = start_run((*LOCKSTEP_RUN, '--external', 'structure'), out, _on(two_hosts, 'b', 'subnet'))
    [command] = printed_commands(run, out, 1)
    node = start_node(command, tmp_path / 'structure.log', _on(two_hosts, 'a', 'subnet'))
    s = finish(run, out, [node])
    assert s['_exit'] == 0 and s['status'] == 'finished', s['_output']
    assert s['lost_messages'] == 0 and s['steps'] == 2000
    for key in ('S_t', 'S_f'):
        assert abs(s[key] - plain_lockstep_run[key]) < 1e-9, (key, s[key], plain_lockstep_run[key])
    ours, plain = read_run(out / 'bag'), read_run(plain_lockstep_run['_out'] / 'bag')
    np.testing.assert_array_equal(ours.topics['/structure/disturbance'].fields['disturbance'],
                                  plain.topics['/structure/disturbance'].fields['disturbance'])
    assert two_hosts.bytes_received('b') > LEAST_BYTES, 'the answers did not cross the link'


@pytest.mark.graph
def test_the_structure_and_an_external_controller_on_another_host(tmp_path, two_hosts) -> None:
    """The structure node and the example external controller on host a, the plant, recorder and scorer on host
    b, found by address with discovery otherwise kept to each host (LOCALHOST and ROS_STATIC_PEERS: the way
    docs/network.md recommends; LOCALHOST alone does not reach the other host); the lockstep scores are the
    controller's plug-in form's offline (which a one-host run equals to 1e-9: test_controllers_graph)."""
    out = tmp_path / 'run'
    run = start_run((*LOCKSTEP_RUN, '--external', 'structure', '--controller', 'external'), out,
                    _on(two_hosts, 'b', 'static-peers'))
    [command] = printed_commands(run, out, 1)
    nodes = [start_node(command, tmp_path / 'structure.log', _on(two_hosts, 'a', 'static-peers')),
             external_controller(out, _on(two_hosts, 'a', 'static-peers'))]
    s = finish(run, out, nodes)
    assert s['_exit'] == 0 and s['status'] == 'finished', s['_output']
    assert s['external_nodes'] == ['structure /numerical_structure', 'controller /external_controller']
    offline = _offline(str(EXAMPLE_PLUGIN))
    for key in ('S_t', 'S_f'):
        assert abs(s[key] - offline[key]) < 1e-9, (key, s[key], offline[key])
    assert two_hosts.bytes_received('b') > LEAST_BYTES


@pytest.mark.wallclock
def test_a_wall_clock_run_across_the_link_reports_the_hop_and_ends_on_link_down(tmp_path, two_hosts) -> None:
    """1 kHz across the link, the structure on host a: the live view served on host b's address is reached from
    host a (with the warning that it is open to that network), the summary reports the hop's latency, and the link
    taken down mid-run ends the run through the watchdog with the ramp to neutral and the bag to that point."""
    out = tmp_path / 'run'
    port = 18700 + two_hosts.subnet
    address = two_hosts.addresses['b']
    run = start_run(('--duration', '8', '--external', 'structure', '--live', str(port), '--live-host', address), out,
                    _on(two_hosts, 'b'))
    [command] = printed_commands(run, out, 1)
    start_node(command, tmp_path / 'structure.log', _on(two_hosts, 'a'))
    try:
        wait_for_step(run, out, 500)
    except RunEndedFirst:               # a stall of the machine tripped the watchdog before step 500
        s = finish(run, out)
        assert ended_by_a_stall(s, out / 'bag', ('/table/state',), plant_exit=s['_exit']), s['_output']
        return
    probe = subprocess.run(_on(two_hosts, 'a')([sys.executable, '-c', 'import sys; from metrics.live_client import '
                                                f'serving; sys.exit(0 if serving({port}, "{address}", 2.0) else 1)']),
                           timeout=30)
    assert probe.returncode == 0, f'the live view at ws://{address}:{port} is not reachable from host a'
    try:
        down_after = wait_for_step(run, out, 2000)
    except RunEndedFirst:               # ... or before step 2000, where the link is taken down
        s = finish(run, out)
        assert ended_by_a_stall(s, out / 'bag', ('/table/state',), plant_exit=s['_exit']), s['_output']
        return
    two_hosts.set_link('a', up=False)
    s = finish(run, out)        # the nodes on host a have lost the run: removing the hosts ends them
    assert f'warning: the live view listens on {address}:{port}, beyond this machine' in s['_output']
    assert s['_exit'] == 5 and s['status'] == 'aborted', s['_output']
    assert 'watchdog' in s['reason'], s['reason']
    assert s['steps'] >= down_after, (s['steps'], down_after)
    assert_ramped_bag(out / 'bag', int(s['steps']), complete=('/table/state',))
    assert 0.0 < s['hop_structure_p50_ms'] < float('inf'), s    # the hop's median across the link, measured
