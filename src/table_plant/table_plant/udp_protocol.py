"""The UDP packet format between the table_plant node and a real-time table target, version 1.

One exchange per control step: the host (table_plant) sends a **command packet** for step k; the target applies
it for one period and answers with a **measurement packet** for the same step k, measured at the end of that
period. All fields little-endian, no padding::

    command packet (host -> target), 44 bytes
      offset size type    field
       0      4   char[4] magic        b'NDEC'
       4      2   uint16  version      1
       6      2   uint16  flags        bit 0: interlocked (the host's ramp to neutral drives);
                                       bit 1: end of run (the target may reset)
       8      8   uint64  step         control step k (0-based)
      16      8   int64   host_time_ns host wall time at sending [ns since the epoch]
      24      8   float64 command      displacement command u [m]
      32      8   float64 disturbance  NDE disturbance u_d [m] (added to u by the target's loop, Eq. 5)
      40      4   uint32  crc32        zlib.crc32 of bytes 0..39

    measurement packet (target -> host), 44 bytes
       0      4   char[4] magic        b'NDEM'
       4      2   uint16  version      1
       6      2   uint16  status       bit 0: running; bit 1: target interlock tripped; bit 2: stroke limit;
                                       bit 3: target watchdog (commands stopped arriving)
       8      8   uint64  step         the step k this measurement answers
      16      8   int64   target_time_ns  target clock at measuring [ns]
      24      8   float64 displacement measured table displacement y0 at the end of step k [m]
      32      8   float64 acceleration measured table acceleration y0'' over step k [m/s^2]
      40      4   uint32  crc32        zlib.crc32 of bytes 0..39

A packet of another size, magic, version or CRC is *malformed* (:class:`MalformedPacketError`).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

from table_plant.errors import TableParameterError, TablePlantError

VERSION = 1
COMMAND_MAGIC = b'NDEC'
MEASUREMENT_MAGIC = b'NDEM'
_BODY = struct.Struct('<4sHHQqdd')
_CRC = struct.Struct('<I')
PACKET_SIZE = _BODY.size + _CRC.size          # 44 bytes, both directions

FLAG_INTERLOCKED = 1 << 0
FLAG_END = 1 << 1
#: Step number of the handshake packet: the target answers it without stepping.
PING_STEP = 2**64 - 1
STATUS_RUNNING = 1 << 0
STATUS_INTERLOCK = 1 << 1
STATUS_STROKE = 1 << 2
STATUS_WATCHDOG = 1 << 3
#: Status bits that mean the target cannot go on: the host aborts when it sees one of them.
STATUS_FAULTS = STATUS_INTERLOCK | STATUS_STROKE | STATUS_WATCHDOG


class MalformedPacketError(TablePlantError, ValueError):
    """A datagram that is not a valid packet of this protocol."""


@dataclass(frozen=True)
class CommandPacket:
    """What the host sends for one step."""

    step: int
    host_time_ns: int
    command: float
    disturbance: float
    flags: int = 0


@dataclass(frozen=True)
class MeasurementPacket:
    """What the target answers for one step."""

    step: int
    target_time_ns: int
    displacement: float
    acceleration: float
    status: int = STATUS_RUNNING


def _pack(magic: bytes, word: int, step: int, time_ns: int, a: float, b: float) -> bytes:
    body = _BODY.pack(magic, VERSION, word, step, time_ns, a, b)
    return body + _CRC.pack(zlib.crc32(body))


def _unpack(data: bytes, magic: bytes) -> tuple:
    if len(data) != PACKET_SIZE:
        raise MalformedPacketError(f'packet of {len(data)} bytes, expected {PACKET_SIZE}')
    body = data[:_BODY.size]
    (crc,) = _CRC.unpack_from(data, _BODY.size)
    if zlib.crc32(body) != crc:
        raise MalformedPacketError('CRC mismatch')
    got_magic, version, word, step, time_ns, a, b = _BODY.unpack(body)
    if got_magic != magic:
        raise MalformedPacketError(f'magic {got_magic!r}, expected {magic!r}')
    if version != VERSION:
        raise MalformedPacketError(f'protocol version {version}, this host speaks {VERSION}')
    return word, step, time_ns, a, b


def encode_command(p: CommandPacket) -> bytes:
    """The 44-byte command datagram."""
    return _pack(COMMAND_MAGIC, p.flags, p.step, p.host_time_ns, p.command, p.disturbance)


def decode_command(data: bytes) -> CommandPacket:
    """Parse a command datagram; raise MalformedPacketError for anything else."""
    flags, step, t, u, ud = _unpack(data, COMMAND_MAGIC)
    return CommandPacket(step=step, host_time_ns=t, command=u, disturbance=ud, flags=flags)


def encode_measurement(p: MeasurementPacket) -> bytes:
    """The 44-byte measurement datagram."""
    return _pack(MEASUREMENT_MAGIC, p.status, p.step, p.target_time_ns, p.displacement, p.acceleration)


def decode_measurement(data: bytes) -> MeasurementPacket:
    """Parse a measurement datagram; raise MalformedPacketError for anything else."""
    status, step, t, y, a = _unpack(data, MEASUREMENT_MAGIC)
    return MeasurementPacket(step=step, target_time_ns=t, displacement=y, acceleration=a, status=status)


def parse_address(text: str, listen: bool = False) -> tuple[str, int]:
    """``'HOST:PORT'`` -> ``(host, port)``; raise TableParameterError naming the expected form.

    ``listen=True`` also allows port 0 (the system picks a free one).
    """
    host, sep, port = text.rpartition(':')
    try:
        number = int(port)
    except ValueError:
        number = -1
    low = 0 if listen else 1
    if not sep or not host or not low <= number < 65536:
        raise TableParameterError(f'address {text!r}: expected HOST:PORT with PORT in {low}..65535')
    return host, number
