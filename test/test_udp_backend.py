"""The hardware path: the UDP packet codec, the UDP backend against the stand-in target, and the graph with it."""

from __future__ import annotations

import math
import re
import struct
import subprocess
import threading
import zlib

import numpy as np
import pytest

from table_plant.backends import UDPTable
from table_plant.errors import TablePlantError, TargetFaultError, TargetProtocolError
from table_plant.models import TableParameters, TablePlant
from table_plant.noise import PAPER_NOISE
from table_plant.target import Fault, StandInTarget
from table_plant.udp_protocol import (FLAG_INTERLOCKED, PACKET_SIZE, STATUS_RUNNING, STATUS_STROKE, CommandPacket,
                                      MalformedPacketError, MeasurementPacket, decode_command, decode_measurement,
                                      encode_command, encode_measurement, parse_address)


# -- the codec -------------------------------------------------------------------------------------------------

@pytest.mark.unit
@pytest.mark.parametrize('packet', [CommandPacket(0, 0, 0.0, 0.0), CommandPacket(2**63, -5, -0.25, 1e-9,
                                                                                    FLAG_INTERLOCKED),
                                    CommandPacket(123456, 1797126143067642227, math.pi, -math.e, 3)],
                         ids=['zeros', 'extremes', 'typical'])
def test_command_packet_round_trip(packet):
    data = encode_command(packet)
    assert len(data) == PACKET_SIZE == 44
    assert decode_command(data) == packet


@pytest.mark.unit
def test_measurement_packet_round_trip_and_layout():
    p = MeasurementPacket(step=7, target_time_ns=11, displacement=0.012, acceleration=-3.5,
                          status=STATUS_RUNNING | STATUS_STROKE)
    data = encode_measurement(p)
    assert decode_measurement(data) == p
    # the documented layout: magic, version, status, step, time, y0, y0'', crc32 of the first 40 bytes
    magic, version, status, step, t, y, a = struct.unpack_from('<4sHHQqdd', data)
    assert (magic, version, status, step, t, y, a) == (b'NDEM', 1, 5, 7, 11, 0.012, -3.5)
    assert struct.unpack_from('<I', data, 40)[0] == zlib.crc32(data[:40])


def _flip(data: bytes, i: int) -> bytes:
    return data[:i] + bytes([data[i] ^ 0x01]) + data[i + 1:]


GOOD = encode_measurement(MeasurementPacket(1, 2, 0.1, 0.2))
WRONG_VERSION_BODY = struct.pack('<4sHHQqdd', b'NDEM', 2, 1, 1, 2, 0.1, 0.2)


@pytest.mark.parametrize('data,match', [
    (b'', 'packet of 0 bytes'),
    (GOOD[:-1], 'packet of 43 bytes'),
    (GOOD + b'\x00', 'packet of 45 bytes'),
    (_flip(GOOD, 30), 'CRC mismatch'),
    (encode_command(CommandPacket(1, 2, 0.1, 0.2)), "magic b'NDEC', expected b'NDEM'"),
    (WRONG_VERSION_BODY + struct.pack('<I', zlib.crc32(WRONG_VERSION_BODY)), 'protocol version 2'),
    (bytes(44), 'CRC mismatch'),
], ids=['empty', 'short', 'long', 'bit-flip', 'command-as-measurement', 'version', 'zeros'])
@pytest.mark.unit
def test_malformed_measurements_are_rejected(data, match):
    with pytest.raises(MalformedPacketError, match=match):
        decode_measurement(data)


@pytest.mark.unit
@pytest.mark.parametrize('text', ['localhost', 'host:', ':80', 'h:0', 'h:70000', 'h:port'])
def test_bad_target_address_is_named(text):
    with pytest.raises(TablePlantError, match='expected HOST:PORT'):
        parse_address(text)


@pytest.mark.unit
def test_fault_specification_is_checked():
    assert Fault.parse('delay:100:5') == Fault('delay', 100, 5.0)
    for bad in ('delay:100', 'noise:5', 'silent', 'silent:-1', 'garbage:x'):
        with pytest.raises(TablePlantError, match='--fault'):
            Fault.parse(bad)


# -- the backend against the stand-in target (in a thread of this process) --------------------------------------

class _Target:
    def __init__(self, fault: Fault | None = None) -> None:
        self.target = StandInTarget(('127.0.0.1', 0), fault=fault)
        self.stop = False
        self.thread = threading.Thread(target=self.target.serve, kwargs={'stop': lambda: self.stop}, daemon=True)
        self.thread.start()

    def backend(self, timeout: float = 0.5) -> UDPTable:
        host, port = self.target.address
        table = UDPTable(host, port, timeout)
        for _ in range(100):
            if table.ready():
                return table
        raise AssertionError('the stand-in target did not answer the handshake')

    def close(self) -> None:
        self.stop = True
        self.thread.join(timeout=5)
        self.target.close()


@pytest.fixture
def target():
    made = []

    def start(fault: Fault | None = None) -> _Target:
        made.append(_Target(fault))
        return made[-1]
    yield start
    for t in made:
        t.close()


@pytest.mark.unit
def test_backend_against_the_stand_in_equals_the_simulated_table(target):
    """The same commands through UDP and through the model in-process: the same measurements, bit for bit."""
    table = target().backend()
    model = TablePlant(TableParameters(), 0.001, noise=PAPER_NOISE)
    rng = np.random.default_rng(3)
    for k in range(2000):
        u, ud = 0.01 * math.sin(2 * math.pi * 1.5 * k * 0.001), 1e-4 * rng.standard_normal()
        got, want = table.step(u, ud), model.step(u, ud)
        assert got is not None
        assert (got.displacement, got.acceleration) == (want.displacement, want.acceleration)
    stats = table.statistics()
    assert stats['udp_timeouts'] == '0' and float(stats['udp_rtt_p50_ms']) < 5.0
    table.close()


@pytest.mark.unit
def test_silent_target_times_out_and_late_packets_are_dropped(target):
    table = target(Fault('delay', 10, 30.0)).backend(timeout=0.01)
    for _ in range(10):
        assert table.step(0.0, 0.0) is not None
    assert table.step(0.0, 0.0) is None                  # step 10 answers 30 ms late: a timeout
    assert table.timeouts == 1
    assert table.step(0.0, 0.0) is None                  # step 11: late as well
    import time
    time.sleep(0.1)                                       # the answers to 10 and 11 arrive meanwhile
    assert table.step(0.0, 0.0) is None                  # step 12: they are dropped as late packets
    assert table.late_packets >= 2 and table.timeouts == 3
    table.close()


@pytest.mark.unit
@pytest.mark.parametrize('fault,error,match', [
    (Fault('sequence', 5), TargetProtocolError, 'answered step 8 while step 5 was awaited'),
    (Fault('garbage', 5), TargetProtocolError, 'malformed packet at step 5'),
], ids=['out-of-sequence', 'garbage'])
def test_protocol_violations_raise(target, fault, error, match):
    table = target(fault).backend()
    for _ in range(5):
        table.step(0.0, 0.0)
    with pytest.raises(error, match=match):
        table.step(0.0, 0.0)
    table.close()


@pytest.mark.unit
def test_target_fault_status_raises(target):
    t = target()
    table = t.backend()
    t.target.status |= STATUS_STROKE
    with pytest.raises(TargetFaultError, match='reports stroke limit at step 0'):
        table.step(0.0, 0.0)
    table.close()


@pytest.mark.unit
def test_target_ramps_to_neutral_by_itself_when_commands_stop(target):
    t = target()
    t.target.ramp_time, t.target.idle_timeout = 0.05, 0.1
    table = t.backend()
    for k in range(300):
        table.step(0.05 * min(1.0, k / 200), 0.0)
    assert abs(t.target.last_input) > 0.04
    import time
    time.sleep(0.4)                                       # > idle_timeout + ramp
    assert t.target.runs_done == 1 and t.target.expected == 0, 'the target ramped and reset'
    table.sock.close()


# -- the graph with the UDP backend against the stand-in target in its own process ------------------------------

class _TargetProcess:
    """``shake-table target`` on a free loopback port, for one run."""

    def __init__(self, *options: str) -> None:
        from conftest import ROOT
        self.proc = subprocess.Popen([str(ROOT / 'scripts' / 'shake-table'), 'target', '--listen', '127.0.0.1:0',
                                      '--runs', '1', *options], stderr=subprocess.PIPE, text=True)
        line = self.proc.stderr.readline()
        assert 'listening on' in line, line
        self.address = line.split('listening on ')[1].split()[0]

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.send_signal(2)
        _, err = self.proc.communicate(timeout=30)
        return err


SHORT = dict(mode='nde', window=(0.0, 5.0), amplitude=0.5)


def _case(**changes):
    """The short case (the default 10-step watchdog, which holds here since the plant's own stalls no longer
    count against its peers)."""
    from shake_table_experiment.case import Case
    return Case(**SHORT, **changes)


@pytest.mark.graph
def test_lockstep_run_through_udp_equals_the_simulated_backend(tmp_path):
    pytest.importorskip('rclpy')
    from metrics.analysis import read_run
    from shake_table_experiment.case import Case
    from shake_table_launch.launch import run_graph
    target = _TargetProcess('--idle-timeout', '10')
    try:
        udp = run_graph(Case(**SHORT), tmp_path / 'udp', clock='lockstep', launch='composed', table_backend='udp',
                        target=target.address)
    finally:
        log = target.stop()
    sim = run_graph(Case(**SHORT), tmp_path / 'sim', clock='lockstep', launch='composed')
    assert udp.summary['status'] == 'finished' and all(c == 0 for c in udp.exit_codes.values()), (udp.summary, log)
    assert udp.summary['S_t'] == sim.summary['S_t'] and udp.summary['S_f'] == sim.summary['S_f']
    a = read_run(tmp_path / 'udp' / 'bag').topics['/table/state'].fields
    b = read_run(tmp_path / 'sim' / 'bag').topics['/table/state'].fields
    np.testing.assert_array_equal(a['acceleration'], b['acceleration'])
    np.testing.assert_array_equal(a['displacement'], b['displacement'])
    assert 'stopped after 1 run(s), 0 malformed packets' in log


@pytest.mark.wallclock
def test_wall_clock_run_through_udp_scores_like_the_simulated_backend(tmp_path):
    pytest.importorskip('rclpy')
    from shake_table_launch.launch import run_graph
    target = _TargetProcess()
    try:
        udp = run_graph(_case(), tmp_path / 'udp', clock='wall', launch='grouped', table_backend='udp',
                        target=target.address)
    finally:
        log = target.stop()
    sim = run_graph(_case(), tmp_path / 'sim', clock='wall', launch='grouped')
    from fault_nodes import assert_finished_or_watchdog
    finished = [assert_finished_or_watchdog(run.summary, run.out_dir / 'bag') for run in (udp, sim)]
    if not all(finished):               # a stall of the machine ended one through the watchdog: handled
        return
    assert udp.summary['steps'] == sim.summary['steps'] == 5000
    assert 'no command for' not in log, 'the run ended with an end-of-run packet, not by the target watchdog'
    late = {'udp': udp.summary['late_steps'], 'simulated': sim.summary['late_steps']}
    if any(late.values()):
        # Late answers were stood in for (beside 2 busy processes: 541 late steps through UDP, S_t 0.68 points
        # lower): the scores are then the stand-ins' as much as the backend's. Lockstep compares the numbers
        # exactly (test_lockstep_run_through_udp_equals_the_simulated_backend); bench/ measures the timing.
        print(f'late steps {late}: the scores are not compared')
        return
    assert udp.summary['S_t'] == pytest.approx(sim.summary['S_t'], abs=0.5)
    assert udp.summary['S_f'] == pytest.approx(sim.summary['S_f'], abs=0.5)


@pytest.mark.parametrize('fault,code,reason,ramped', [
    ('silent:2000', 5, r'watchdog: no answer from udp target', True),
    ('delay:2000:20', 5, r'watchdog: no answer from udp target', True),
    ('sequence:2000', 7, r'answered step 2003 while step 2000 was awaited \(out of sequence\)', False),
    # A malformed packet carries no step it can be trusted for: it is reported at the step awaited when it came,
    # 2001 when the answer to step 2000 was late (the stand-in lags a step now and then on 2 shared cores).
    ('garbage:2000', 7, r'sent a malformed packet at step 200[01]:', False),
], ids=['target-stops', 'late-packets', 'out-of-sequence', 'garbage'])
@pytest.mark.wallclock
def test_table_faults_through_udp_abort_cleanly(tmp_path, fault, code, reason, ramped):
    pytest.importorskip('rclpy')
    from metrics.analysis import read_run
    from shake_table_launch.launch import run_graph
    target = _TargetProcess('--fault', fault)
    try:
        # The default launch: the recorder and the scorer in a process of their own, at nice -5. Composed (the
        # whole graph in one process) they shared the loop's executor, and beside 2 busy processes lost states
        # before the fault in 3 of 4 runs of the wall-clock tier (docs/reliability.md)
        out = run_graph(_case(), tmp_path / 'run', clock='wall', launch='grouped', table_backend='udp',
                        target=target.address)
    finally:
        target.stop()
    s = out.summary
    from fault_nodes import ended_by_a_stall
    if ended_by_a_stall(s, tmp_path / 'run' / 'bag', ('/table/state',), plant_exit=out.exit_codes['loop'],
                        fault_steps=(2000, float('inf'))):
        return                          # a stall of the machine tripped the watchdog before the fault at 2000
    assert s['status'] == 'aborted' and re.search(reason, s['reason']), s
    assert out.exit_codes['loop'] == code, out.exit_codes              # the plant's process
    assert all(c == 0 for n, c in out.exit_codes.items() if n != 'loop'), out.exit_codes
    assert s['lost_messages'] == 0, s['lost_by_topic']
    run = read_run(tmp_path / 'run' / 'bag')
    trip = run.steps_run
    assert 2000 <= trip <= 2052
    state = run.topics['/table/state']
    assert not np.any(np.isnan(state.stamps)) and not np.any(state.fields['interlocked'][:trip])
    ramp_states = int(np.sum(state.fields['interlocked']))
    if ramped:
        assert ramp_states == 1000
    else:       # the target keeps breaking the protocol: the ramp ends at its next packet (after any timeouts)
        assert ramp_states < 10, ramp_states
