"""The per-step messages on the wire: read and written as CDR bytes in place, without rclpy's message objects.

Every per-step message (``TableState``, ``ControllerCommand``, ``StructureDisturbance``) is ``uint32 run``,
``std_msgs/Header header``, ``uint64 step``, then float64 fields (and, for ``TableState``, ``uint32 late_answers``
and ``bool interlocked``; for ``ControllerCommand``, the ``float64[] diagnostics`` - a uint32 count, padding to the
8-byte alignment, the values - and a float64 after it). In CDR (XCDR1, the encapsulation rmw_fastrtps writes) that is: a 4-byte encapsulation
header, then from offset 4 the run, the stamp (int32 sec, uint32 nanosec), the frame_id (uint32 length counting
its NUL, the bytes), padding to the 8-byte alignment of ``step`` counted from offset 4, the step and the rest.

Why: in the 1 kHz loop process, taking a message into a Python object (rclpy's conversion) cost ~29 us and
building and publishing one about as much, for messages of which a node reads three fields; ``struct`` reads and
writes them in 1-2 us. A subscription created with ``raw=True`` hands its callback the bytes; ``Publisher.publish``
of ``bytes`` publishes them as they are. The bytes are the ones rclpy would write (tested field by field and byte
for byte against ``rclpy.serialization``), so the recorder, the bag and every other subscriber see the same
messages. No rclpy here: the cores and the tests can use it.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Sequence

#: The encapsulation header of little-endian plain CDR (what rmw_fastrtps writes on x86 and arm64).
CDR_LE = b'\x00\x01\x00\x00'
#: run, stamp sec, stamp nanosec, frame_id length (with its NUL), from offset 4; by byte order (flag bit 0 set: LE)
_HEAD = (struct.Struct('>IiII'), struct.Struct('<IiII'))
_STEP = (struct.Struct('>Q'), struct.Struct('<Q'))


def _body(raw: bytes, head: struct.Struct) -> tuple[tuple, int]:
    """The header fields of a per-step message and where its ``step`` starts."""
    fields = head.unpack_from(raw, 4)
    return fields, 4 + ((16 + fields[3] + 7) & ~7)


class WireType:
    """The layout of one per-step message type: its float64 fields, then its trailing fields.

    Parameters
    ----------
    name : str
        The message type (``shake_table_msgs/msg/TableState``).
    doubles : sequence of str
        The float64 fields after ``step``, in order.
    tail : sequence of (str, str)
        Fields after them as (name, struct code): ``('late_answers', 'I')``, ``('interlocked', '?')``.
    sequence : str, optional
        The name of a ``float64[]`` field after them (read as a tuple; written from a sequence).
    trailing : sequence of str
        float64 fields after the sequence. A message should not end in a sequence: Fast CDR pads an empty one for
        its elements, rosbags does not (and then refuses the message as the wrong size); a float64 after it
        gives both the same bytes.
    """

    def __init__(self, name: str, doubles: Sequence[str], tail: Sequence[tuple[str, str]] = (),
                 sequence: str | None = None, trailing: Sequence[str] = ()) -> None:
        self.name = name
        self.fields = ('step', *doubles, *(n for n, _ in tail), *trailing)
        self.sequence = sequence
        self.trailing = tuple(trailing)
        self.body = 'Q' + 'd' * len(doubles) + ''.join(c for _, c in tail)
        self._le = struct.Struct('<' + self.body)
        self._be = struct.Struct('>' + self.body)
        self.view = _view_class(name.rsplit('/', 1)[-1] + 'View',
                                ('run', 'stamp_ns', *self.fields, *((sequence,) if sequence else ())))

    def read(self, raw: bytes):
        """The message's fields as a view (attributes ``run``, ``stamp_ns``, ``step`` and the others)."""
        little = raw[1] & 1
        head, pos = _body(raw, _HEAD[little])
        layout = self._le if little else self._be
        values = layout.unpack_from(raw, pos)
        if self.sequence is None:
            return self.view(head[0], head[1] * 1_000_000_000 + head[2], *values)
        order = '<' if little else '>'
        at = pos + layout.size
        at += -(at - 4) % 4                     # the count's 4-byte alignment, from the CDR origin (offset 4)
        count = struct.unpack_from(order + 'I', raw, at)[0]
        at += 4
        at += -(at - 4) % 8                     # the values' 8-byte alignment
        items = struct.unpack_from(order + 'd' * (count + len(self.trailing)), raw, at)
        return self.view(head[0], head[1] * 1_000_000_000 + head[2], *values, *items[count:], items[:count])

    def replace(self, raw: bytes, **changes: float) -> bytes:
        """``raw`` with some fields after the header changed (``step``, ``disturbance``, ...; not those after a
        sequence), the header kept."""
        little = raw[1] & 1
        _, pos = _body(raw, _HEAD[little])
        layout = self._le if little else self._be
        values = list(layout.unpack_from(raw, pos))
        for name, value in changes.items():
            values[self.fields.index(name)] = value
        out = bytearray(raw)
        layout.pack_into(out, pos, *values)
        return bytes(out)

    def writer(self, frame_id: str) -> WireWriter:
        """A writer of this type with the header's ``frame_id``."""
        return WireWriter(self, frame_id)


class WireWriter:
    """Writes messages of one :class:`WireType` and one ``frame_id`` as CDR bytes, stamped with the wall time now
    (``time.time_ns``: cheaper in the 1 kHz path than a ROS clock, and the same time without sim time)."""

    def __init__(self, wire: WireType, frame_id: str) -> None:
        frame = frame_id.encode() + b'\x00'
        pad = ((16 + len(frame) + 7) & ~7) - (16 + len(frame))
        self._frame = frame
        self._struct = struct.Struct(f'<IiII{len(frame)}s{pad}x' + wire.body)
        self.fields = wire.fields
        self._sequenced = wire.sequence is not None
        self._fixed = len(wire.fields) - 1 - len(wire.trailing)      # the values before the sequence
        self._trailing = len(wire.trailing)
        self._sequences: dict[int, struct.Struct] = {}      # what follows the fixed part, by the sequence's length

    def _sequence(self, count: int) -> struct.Struct:
        layout = self._sequences.get(count)
        if layout is None:
            end = 4 + self._struct.size                      # where the count goes (from the buffer's start)
            pad = -(end - 4) % 4
            gap = -(end + pad + 4 - 4) % 8                   # the values' alignment (the trailing doubles' too)
            layout = self._sequences[count] = struct.Struct(f'<{pad}xI{gap}x' + 'd' * (count + self._trailing))
        return layout

    def write(self, run: int, step: int, *values: float, stamp_ns: int | None = None,
              sequence: Sequence[float] = ()) -> bytes:
        """The CDR bytes of one message: ``values`` are the fields after ``step``, in the type's order (for a type
        with a sequence: those before it, then those after it); ``sequence`` its ``float64[]``."""
        now = time.time_ns() if stamp_ns is None else stamp_ns
        if not self._sequenced:
            return CDR_LE + self._struct.pack(run, now // 1_000_000_000, now % 1_000_000_000, len(self._frame),
                                              self._frame, step, *values)
        fixed = self._fixed
        head = self._struct.pack(run, now // 1_000_000_000, now % 1_000_000_000, len(self._frame), self._frame, step,
                                 *values[:fixed])
        return CDR_LE + head + self._sequence(len(sequence)).pack(len(sequence), *sequence, *values[fixed:])


def step_of(raw: bytes) -> int:
    """The ``step`` of any per-step message's CDR bytes."""
    little = raw[1] & 1
    return _STEP[little].unpack_from(raw, _body(raw, _HEAD[little])[1])[0]


def _view_class(name: str, fields: Sequence[str]) -> type:
    """A small class with ``fields`` as slots, filled positionally (cheaper to build than a namedtuple's
    attribute access is to read, and read like the message)."""
    args = ', '.join(fields)
    body = ''.join(f'\n    self.{f} = {f}' for f in fields) or '\n    pass'
    namespace: dict = {}
    exec(f'def __init__(self, {args}):{body}', namespace)      # noqa: S102 - fixed field names, no user input
    return type(name, (), {'__slots__': tuple(fields), '__init__': namespace['__init__'],
                           '__repr__': lambda self: f'{name}(' + ', '.join(f'{f}={getattr(self, f)!r}'
                                                                        for f in fields) + ')'})


TABLE_STATE = WireType('shake_table_msgs/msg/TableState',
                       ('displacement', 'acceleration', 'command', 'disturbance', 'structure_force',
                        'structure_drift', 'structure_restoring_force'),
                       (('late_answers', 'I'), ('interlocked', '?')))
CONTROLLER_COMMAND = WireType('shake_table_msgs/msg/ControllerCommand', ('command', 'feedforward', 'feedback'),
                              sequence='diagnostics', trailing=('next_feedforward',))
STRUCTURE_DISTURBANCE = WireType('shake_table_msgs/msg/StructureDisturbance',
                                 ('disturbance', 'force', 'drift', 'restoring_force', 'table_velocity'))
