"""Recovering the bag of a killed recorder: complete chunks kept, the partial one dropped, clear errors."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from metrics.analysis import read_run
from metrics.bag import MSG_PACKAGE, flush_chunk, project_typestore
from metrics.errors import BagError
from metrics.recovery import recover_bag
from shake_table_bringup.cli import main

pytestmark = pytest.mark.unit

PER_CHUNK = 100


def _killed_bag(tmp_path, states: int, cut: int = 37, compressed: bool = False):
    """A bag written the way the recorder writes (a chunk per flush), then cut ``cut`` bytes into a last,
    partial chunk and left without metadata.yaml, as a SIGKILL leaves it (``compressed``: zstd chunks)."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    store = project_typestore()
    T = store.types
    full = tmp_path / 'full'
    w = Writer(full, version=9, storage_plugin=StoragePlugin.MCAP)
    if compressed:
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    w.open()
    conn = w.add_connection('/table/state', f'{MSG_PACKAGE}/msg/TableState', typestore=store)
    sizes = []
    for k in range(states + PER_CHUNK // 2):       # the last half chunk is never flushed
        msg = T[f'{MSG_PACKAGE}/msg/TableState'](
            run=7, header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=k // 1000,
                                                                                   nanosec=(k % 1000) * 10**6),
                                            frame_id='table'),
            step=k, displacement=1e-3 * k, acceleration=0.0, command=0.0, disturbance=0.0, structure_force=0.0,
            structure_drift=0.0, structure_restoring_force=0.0, late_answers=0, interlocked=False)
        w.write(conn, 10**6 * (k + 1), store.serialize_cdr(msg, f'{MSG_PACKAGE}/msg/TableState'))
        if (k + 1) % PER_CHUNK == 0 and k < states:
            sizes.append(flush_chunk(w))
    w.close()                                       # writes the last chunk after the flushed ones: cut into it
    data = (full / 'full.mcap').read_bytes()
    killed = tmp_path / 'bag'
    killed.mkdir()
    (killed / 'bag.mcap').write_bytes(data[:sizes[-1] + cut])
    return killed


def test_recovered_bag_holds_every_flushed_message(tmp_path, capfd):
    bag = _killed_bag(tmp_path, 500)
    assert main(['recover', str(bag)]) == 0
    assert 'recovered 500 messages from 5 complete chunks' in capfd.readouterr().out
    run = read_run(bag)
    state = run.topics['/table/state']
    assert state.steps.size == 500 and not np.any(np.isnan(state.stamps))
    np.testing.assert_allclose(state.fields['displacement'], 1e-3 * np.arange(500))
    assert run.steps_run == 500, 'without an end status the run is the gap-free prefix'
    assert (tmp_path / 'bag.killed' / 'bag.mcap').is_file(), 'the original is kept'


def test_compressed_chunks_are_recovered(tmp_path):
    """zstd chunks (rosbag2's storage compression) are read by the mcap library like plain ones."""
    report = recover_bag(_killed_bag(tmp_path, 400, compressed=True))
    assert report.messages == 400 and report.chunks == 4
    np.testing.assert_allclose(read_run(tmp_path / 'bag').state.fields['displacement'], 1e-3 * np.arange(400))


def test_partial_record_is_dropped_and_counted(tmp_path):
    report = recover_bag(_killed_bag(tmp_path, 300, cut=1000))
    assert report.messages == 300 and report.chunks == 3 and report.truncated_bytes == 1000


@pytest.mark.parametrize('damage,match', [
    ('finalised', 'the bag is finalised and whole'),
    ('not-mcap', 'not an MCAP file'),
    ('no-chunk', 'no complete chunk to recover'),
    ('two-files', 'expected one .mcap file'),
], ids=['finalised', 'not-mcap', 'no-chunk', 'two-files'])
def test_what_cannot_be_recovered_is_named(tmp_path, damage, match):
    bag = _killed_bag(tmp_path, 200)
    mcap = bag / 'bag.mcap'
    if damage == 'finalised':              # whole: nothing to recover (a finalised bag cut short is recovered)
        shutil.copy(tmp_path / 'full' / 'full.mcap', mcap)
        (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    elif damage == 'not-mcap':
        mcap.write_bytes(b'SQLite format 3\x00' + bytes(100))
    elif damage == 'no-chunk':
        mcap.write_bytes(mcap.read_bytes()[:60])
    else:
        shutil.copy(mcap, bag / 'other.mcap')
    with pytest.raises(BagError, match=match):
        recover_bag(bag)
    assert not (tmp_path / 'bag.killed').exists()
