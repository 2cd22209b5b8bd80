"""Recovering the bag of a recorder that was killed hard (SIGKILL, power loss).

The recorder writes MCAP and closes a chunk every ``flush_interval`` (0.5 s by default), so a killed recorder
leaves a file of complete chunks followed by at most one partial record, and no summary, footer or
``metadata.yaml``. rosbags cannot open such a file; :func:`recover_bag` reads it record by record (MCAP
specification: opcode u8, length u64, content), keeps every message of the complete chunks, and writes them to
a new, finalised bag (``shake-table recover BAG``; ``shake-table run`` does it by itself). The original directory
is kept next to it as ``<bag>.killed`` for inspection.

Loss bound: the messages received after the last closed chunk - at most one flush interval of the run, plus what
was still queued in the recorder's DDS reader.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer

from metrics.bag import project_typestore
from metrics.errors import BagError

_MAGIC = b'\x89MCAP0\r\n'
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x03, 0x04, 0x05, 0x06


@dataclass
class RecoveryReport:
    """What :func:`recover_bag` found."""

    bag: Path
    messages: int = 0
    chunks: int = 0
    truncated_bytes: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    original: Path | None = None        # where the original directory was kept


class _Cursor:
    def __init__(self, data: bytes | memoryview) -> None:
        self.data = memoryview(data)
        self.pos = 0

    def u16(self) -> int:
        (v,) = struct.unpack_from('<H', self.data, self.pos)
        self.pos += 2
        return v

    def u32(self) -> int:
        (v,) = struct.unpack_from('<I', self.data, self.pos)
        self.pos += 4
        return v

    def u64(self) -> int:
        (v,) = struct.unpack_from('<Q', self.data, self.pos)
        self.pos += 8
        return v

    def raw(self, n: int) -> memoryview:
        if self.pos + n > len(self.data):
            raise struct.error('record runs past its end')
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def string(self) -> str:
        return bytes(self.raw(self.u32())).decode()


def _records(data: memoryview):
    """(opcode, content) of every complete record; the last item is the number of trailing bytes left."""
    pos = len(_MAGIC)
    while pos + 9 <= len(data):
        op = data[pos]
        (length,) = struct.unpack_from('<Q', data, pos + 1)
        if pos + 9 + length > len(data):
            break
        yield op, data[pos + 9:pos + 9 + length]
        pos += 9 + length
    yield None, len(data) - pos


def _scan(data: memoryview, schemas: dict, channels: dict, messages: list, report: RecoveryReport,
          nested: bool = False) -> None:
    for op, content in _records(data):
        if op is None:
            if not nested:
                report.truncated_bytes = content
            return
        c = _Cursor(content)
        if op == _OP_SCHEMA:
            sid = c.u16()
            schemas[sid] = c.string()
        elif op == _OP_CHANNEL:
            cid = c.u16()
            sid = c.u16()
            channels[cid] = (c.string(), sid)
        elif op == _OP_MESSAGE:
            cid = c.u16()
            c.u32()
            log_time = c.u64()
            c.u64()
            messages.append((log_time, cid, bytes(content[c.pos:])))
        elif op == _OP_CHUNK and not nested:
            c.u64(), c.u64(), c.u64(), c.u32()
            compression = c.string()
            if compression:
                raise BagError(f'{report.bag}: chunk compression {compression!r} is not recoverable here')
            records = c.raw(c.u64())
            inner = memoryview(_MAGIC + bytes(records))
            _scan(inner, schemas, channels, messages, report, nested=True)
            report.chunks += 1


def recover_bag(bag: str | Path) -> RecoveryReport:
    """Rebuild a finalised bag from the complete chunks of a killed recorder's MCAP file.

    Parameters
    ----------
    bag : path
        The bag directory: one ``*.mcap`` file without ``metadata.yaml`` (a recorder killed), or with it but
        cut short (a copy cut short, a full disk).

    Returns
    -------
    RecoveryReport
        Messages kept per topic, chunks read and the bytes of the partial record dropped.

    Raises
    ------
    BagError
        The directory is not an unfinished MCAP bag, or nothing in it can be read.
    """
    path = Path(bag)
    files = sorted(path.glob('*.mcap'))
    if len(files) != 1:
        raise BagError(f'{path}: expected one .mcap file to recover, found {len(files)}')
    finalised = (path / 'metadata.yaml').exists()
    if finalised and not truncated(path):
        raise BagError(f'{path}: the bag is finalised and whole (metadata.yaml, and its MCAP file ends properly); '
                       'nothing to recover')
    data = memoryview(files[0].read_bytes())
    if bytes(data[:len(_MAGIC)]) != _MAGIC:
        raise BagError(f'{files[0]}: not an MCAP file (bad magic)')
    report = RecoveryReport(bag=path)
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int]] = {}
    messages: list[tuple[int, int, bytes]] = []
    _scan(data, schemas, channels, messages, report)
    if not channels:
        raise BagError(f'{files[0]}: no complete chunk to recover (the recorder died before its first flush)')
    store = project_typestore()
    tmp = path.with_name(path.name + '.recovering')
    # The original is kept: .killed (a recorder killed before finalising) or .truncated (a finalised bag cut short).
    killed = path.with_name(path.name + ('.truncated' if finalised else '.killed'))
    for stale in (tmp, killed):
        if stale.exists():
            raise BagError(f'{stale} exists: remove it before recovering {path}')
    writer = Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conns = {cid: writer.add_connection(topic, schemas[sid], typestore=store)
             for cid, (topic, sid) in channels.items()}
    messages.sort(key=lambda m: m[0])
    for log_time, cid, raw in messages:
        writer.write(conns[cid], log_time, raw)
        topic = channels[cid][0]
        report.per_topic[topic] = report.per_topic.get(topic, 0) + 1
    writer.close()
    report.messages = len(messages)
    report.original = killed
    path.rename(killed)
    tmp.rename(path)
    return report


def truncated(bag: str | Path) -> bool:
    """True when the bag's MCAP file does not end with the MCAP magic: cut short (a recorder killed, a copy cut
    short, a disk that filled), whether or not ``metadata.yaml`` was written."""
    files = sorted(Path(bag).glob('*.mcap'))
    if len(files) != 1:
        return False
    with open(files[0], 'rb') as f:
        size = f.seek(0, 2)
        if size < 2 * len(_MAGIC):
            return True
        f.seek(size - len(_MAGIC))
        return f.read() != _MAGIC
