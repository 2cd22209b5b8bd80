"""Recovering the bag of a recorder that was killed hard (SIGKILL, power loss).

The recorder writes MCAP and closes a chunk every ``flush_interval`` (0.5 s by default), so a killed recorder
leaves a file of complete chunks followed by at most one partial record, and no summary, footer or
``metadata.yaml``. rosbags cannot open such a file; :func:`recover_bag` reads it in order with the ``mcap``
library (its stream reader needs no summary), keeps every message of the complete chunks, and writes them to
a new, finalised bag (``shake-table recover BAG``; ``shake-table run`` does it by itself). The original directory
is kept next to it as ``<bag>.killed`` for inspection.

Loss bound: the messages received after the last closed chunk - at most one flush interval of the run, plus what
was still queued in the recorder's DDS reader.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import MCAP0_MAGIC
from rosbags.rosbag2 import StoragePlugin, Writer

from metrics.bag import project_typestore
from metrics.errors import BagError

_MAGIC = MCAP0_MAGIC


@dataclass
class RecoveryReport:
    """What :func:`recover_bag` found."""

    bag: Path
    messages: int = 0
    chunks: int = 0
    truncated_bytes: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    original: Path | None = None        # where the original directory was kept


def _scan(path: Path, report: RecoveryReport) -> tuple[dict[int, str], dict[int, tuple[str, int]],
                                                       list[tuple[int, int, bytes]]]:
    """Schemas, channels and messages of every complete record of the MCAP file ``path`` (the ``mcap`` library
    reads it in order; a record cut short ends the scan - ``EndOfFile`` when its body is short, ``struct.error``
    when its header is - and its bytes are counted). Chunk CRCs are checked where the writer stored them."""
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int]] = {}
    messages: list[tuple[int, int, bytes]] = []
    with open(path, 'rb') as f:
        size = f.seek(0, 2)
        f.seek(0)
        reader = StreamReader(f, emit_chunks=True)
        end = len(_MAGIC)
        try:
            for record in reader.records:
                inner = breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) else [record]
                for item in inner:
                    if isinstance(item, Schema):
                        schemas[item.id] = item.name
                    elif isinstance(item, Channel):
                        channels[item.id] = (item.topic, item.schema_id)
                    elif isinstance(item, Message):
                        messages.append((item.log_time, item.channel_id, item.data))
                report.chunks += isinstance(record, Chunk)
                end = f.tell()
        except (EndOfFile, struct.error):
            pass
        except McapError as err:
            raise BagError(f'{path}: unreadable MCAP record after byte {end}: {err}') from err
    report.truncated_bytes = size - end
    return schemas, channels, messages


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
    with open(files[0], 'rb') as f:
        if f.read(len(_MAGIC)) != _MAGIC:
            raise BagError(f'{files[0]}: not an MCAP file (bad magic)')
    report = RecoveryReport(bag=path)
    schemas, channels, messages = _scan(files[0], report)
    if not channels:
        raise BagError(f'{files[0]}: no complete chunk to recover (the recorder died before its first flush)')
    store = project_typestore()
    tmp = path.with_name(path.name + '.recovering')
    # The original is kept: .killed (a recorder killed before finalising) or .truncated (a finalised bag cut short).
    killed = path.with_name(path.name + ('.truncated' if finalised else '.killed'))
    for stale in (tmp, killed):
        if stale.exists():
            raise BagError(f'{stale} exists: remove it before recovering {path}')
    try:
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
    except OSError as err:
        import shutil
        shutil.rmtree(tmp, ignore_errors=True)      # nothing half-written; the original is untouched
        size = files[0].stat().st_size
        raise BagError(f'{path}: the recovered bag cannot be written next to it ({err.strerror or err}); it needs '
                       f'about {size / 1e6:.1f} MB free on {path.parent}: free space, then run shake-table recover '
                       f'{path}') from err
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
