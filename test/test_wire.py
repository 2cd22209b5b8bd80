"""The per-step messages read and written in place (shake_table_graph.wire) against rclpy's serialisation."""

from __future__ import annotations

import math

import pytest

pytest.importorskip('rclpy')

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

import shake_table_msgs.msg as msgs  # noqa: E402
from shake_table_graph.wire import (CONTROLLER_COMMAND, STRUCTURE_DISTURBANCE, TABLE_STATE,  # noqa: E402
                                    step_of)

pytestmark = pytest.mark.unit
WIRES = {'TableState': TABLE_STATE, 'ControllerCommand': CONTROLLER_COMMAND,
         'StructureDisturbance': STRUCTURE_DISTURBANCE}
FRAMES = ['', 'table', 'structure', 'controller', 'abcdefg', 'a frame id of 23 chars.']


def _message(name: str, frame_id: str):
    cls = getattr(msgs, name)
    msg = cls()
    msg.run = 0xDEADBEEF
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_765_000_000, 123_456_789
    msg.step = 123_456_789_012
    for i, f in enumerate(WIRES[name].fields[1:]):
        kind = cls.get_fields_and_field_types()[f]
        setattr(msg, f, {'double': 1.5 + i / 7, 'uint32': 7, 'boolean': True}[kind])
    return msg


def _padding(frame_id: str, name: str = '') -> set[int]:
    """Where rclpy leaves alignment bytes uninitialised (they carry no value): after the frame_id, and in a
    ControllerCommand between the count of its diagnostics and their values."""
    end = 4 + 16 + len(frame_id) + 1
    step = 4 + ((16 + len(frame_id) + 1 + 7) & ~7)
    pad = set(range(end, step))
    if name == 'ControllerCommand':
        count = step + 8 + 8 * 3                 # after step and the three float64 fields before the diagnostics
        pad |= set(range(count + 4, count + 4 + (-(count + 4 - 4) % 8)))
    return pad


@pytest.mark.parametrize('frame_id', FRAMES, ids=lambda f: f'frame{len(f)}')
@pytest.mark.parametrize('name', WIRES)
def test_read_gives_every_field_rclpy_wrote(name, frame_id):
    msg = _message(name, frame_id)
    view = WIRES[name].read(serialize_message(msg))
    assert view.run == msg.run and view.step == msg.step
    assert view.stamp_ns == 1_765_000_000_123_456_789
    for f in WIRES[name].fields:
        assert getattr(view, f) == getattr(msg, f), f


@pytest.mark.parametrize('frame_id', FRAMES, ids=lambda f: f'frame{len(f)}')
@pytest.mark.parametrize('name', WIRES)
def test_write_gives_the_bytes_rclpy_writes(name, frame_id):
    msg = _message(name, frame_id)
    ours = WIRES[name].writer(frame_id).write(msg.run, msg.step, *[getattr(msg, f) for f in WIRES[name].fields[1:]],
                                              stamp_ns=1_765_000_000_123_456_789)
    theirs = serialize_message(msg)
    assert len(ours) == len(theirs)
    pad = _padding(frame_id, name)
    assert [i for i in range(len(ours)) if ours[i] != theirs[i] and i not in pad] == []
    assert deserialize_message(ours, getattr(msgs, name)) == msg
    assert step_of(ours) == msg.step


@pytest.mark.parametrize('frame_id', FRAMES, ids=lambda f: f'frame{len(f)}')
@pytest.mark.parametrize('diagnostics', [(), (0.25,), (1.5, -2.0, 1e-300)], ids=['none', 'one', 'three'])
def test_the_commands_diagnostics_are_read_and_written_as_rclpy_does(frame_id, diagnostics):
    msg = _message('ControllerCommand', frame_id)
    msg.diagnostics = list(diagnostics)
    theirs = serialize_message(msg)
    assert CONTROLLER_COMMAND.read(theirs).diagnostics == diagnostics
    fields = CONTROLLER_COMMAND.fields[1:]
    ours = CONTROLLER_COMMAND.writer(frame_id).write(msg.run, msg.step, *[getattr(msg, f) for f in fields],
                                                     stamp_ns=1_765_000_000_123_456_789, sequence=diagnostics)
    assert len(ours) == len(theirs)
    pad = _padding(frame_id, 'ControllerCommand')
    assert [i for i in range(len(ours)) if ours[i] != theirs[i] and i not in pad] == []
    assert deserialize_message(ours, msgs.ControllerCommand) == msg


def test_a_written_message_is_stamped_now():
    import time
    before = time.time_ns()
    view = CONTROLLER_COMMAND.read(CONTROLLER_COMMAND.writer('controller').write(1, 2, *range(4)))
    assert before <= view.stamp_ns <= time.time_ns()


def test_replace_changes_only_the_named_fields():
    msg = _message('StructureDisturbance', 'structure')
    raw = STRUCTURE_DISTURBANCE.replace(serialize_message(msg), disturbance=float('nan'), step=5)
    out = deserialize_message(raw, msgs.StructureDisturbance)
    assert math.isnan(out.disturbance) and out.step == 5
    assert (out.force, out.drift, out.header, out.run) == (msg.force, msg.drift, msg.header, msg.run)
