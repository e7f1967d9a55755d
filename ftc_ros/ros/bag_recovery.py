"""Recover what a killed recorder wrote: an MCAP bag without its summary or metadata.yaml.

    recover_bag BAG [--out NEW_BAG]

A rosbag2 MCAP writer writes its messages to the file in chunks (``rosbags``: about 1 MiB
each, as they fill; the recorder closes one every ``flush_period_s``, 1 s by default; ``ros2
bag record`` alike), but the file's summary and the bag's ``metadata.yaml`` only when it is
closed.  A recorder
killed with SIGKILL (or by the kernel's out-of-memory killer, or a power cut) so leaves a
bag that no rosbag2 reader opens, though every chunk it finished is on disk.  This tool
scans the file's records in order (the MCAP format: https://mcap.dev/spec), keeps every
complete chunk, schema, channel and message up to the first record that is cut short or
damaged (a chunk whose contents are damaged is skipped and named, its messages lost,
and the scan goes on at the next record, which its length gives), and writes them,
unchanged (the same CDR bytes and log times, each topic with its offered QoS), to a new
bag, closed and complete; the message definitions of the ROS 2
Jazzy types are Jazzy's, those of other types the bag's own.  The damaged bag is only
read.  What the writer still held in memory (the recorder's last second) is lost.

sqlite3 bags are not recovered: this tool reads MCAP files.
"""
from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
import sys

from ftc_contracts.console import error
from ftc_contracts.processes import stops_on_ctrl_c

MAGIC = b'\x89MCAP0\r\n'
#: MCAP record opcodes (https://mcap.dev/spec#records) that this tool reads.
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END = (
    0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x0F)


_CHUNKS = ('a writer killed before it wrote its first chunk leaves none: the recorder writes '
           'one every flush_period_s, rosbags alone every 1 MiB or so')


class RecoveryError(ValueError):
    """Nothing can be recovered from the bag (named in the message)."""


@dataclass
class _Channel:
    topic: str
    msgtype: str
    msgdef: str
    encoding: str       # the schema's: ros2msg or ros2idl
    qos: str = ''       # the channel's offered_qos_profiles (YAML), as rosbag2 writes it


@dataclass
class Recovered:
    """What :func:`recover_bag` wrote."""

    source: Path
    out: Path
    messages: int
    #: messages per topic
    topics: dict[str, int]
    #: bytes of the source file read as complete records, and the file's size
    bytes_used: int
    file_bytes: int
    #: why the scan stopped: 'end of data' (the file was closed) or what was cut short
    stopped: str
    first_stamp_ns: int | None = None
    last_stamp_ns: int | None = None
    skipped: Counter = field(default_factory=Counter)


class _Reader:
    """Little-endian MCAP fields over ``buf[pos:end]``; IndexError past the end."""

    def __init__(self, buf: memoryview, pos: int = 0, end: int | None = None):
        self.buf, self.pos = buf, pos
        self.end = len(buf) if end is None else end

    def take(self, n: int) -> memoryview:
        if n < 0 or self.pos + n > self.end:
            raise IndexError('field runs past its record')
        out = self.buf[self.pos:self.pos + n]
        self.pos += n
        return out

    def uint(self, n: int) -> int:
        return int.from_bytes(self.take(n), 'little')

    def string(self) -> str:
        return bytes(self.take(self.uint(4))).decode('utf-8')


def _records(buf: memoryview, pos: int, end: int) -> Iterator[tuple[int, int, int]]:
    """(opcode, body start, body end) of each complete record of ``buf[pos:end]``, in
    order; a record cut short ends the iteration."""
    while pos + 9 <= end:
        op = buf[pos]
        n = int.from_bytes(buf[pos + 1:pos + 9], 'little')
        if pos + 9 + n > end:
            break
        yield op, pos + 9, pos + 9 + n
        pos += 9 + n


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == '':
        return data
    try:
        if compression == 'zstd':
            try:
                from compression import zstd
            except ImportError:
                from backports import zstd
            return zstd.decompress(data)
        if compression == 'lz4':
            from lz4.frame import decompress
            return decompress(data)
    except ImportError as exc:   # not damage: this machine cannot read the chunks
        raise RecoveryError(f'the bag\'s chunks are {compression}-compressed, and {exc.name} '
                            'is not installed here') from None
    raise ValueError(f'unknown chunk compression {compression!r}')


class _Scan:
    """The schemas, channels and messages of an MCAP file, in file order."""

    def __init__(self, buf: memoryview):
        self.buf = buf
        self.schemas: dict[int, tuple[str, str, str]] = {}   # id -> (name, encoding, data)
        self.channels: dict[int, _Channel] = {}
        self.order: list[int] = []                            # channel ids as first seen
        self.messages: list[tuple[int, int, bytes]] = []      # (channel id, log time, data)
        self.skipped: Counter = Counter()

    def inner(self, op: int, body: _Reader) -> None:
        """One schema, channel or message record (top level or within a chunk)."""
        if op == OP_SCHEMA:
            sid, name, encoding = body.uint(2), body.string(), body.string()
            data = bytes(body.take(body.uint(4))).decode('utf-8')
            self.schemas[sid] = (name, encoding, data)
        elif op == OP_CHANNEL:
            cid, sid, topic, _enc = body.uint(2), body.uint(2), body.string(), body.string()
            size = body.uint(4)
            meta = _Reader(body.buf, body.pos, body.pos + size)
            body.take(size)
            fields = {}
            while meta.pos < meta.end:
                key = meta.string()
                fields[key] = meta.string()
            if sid not in self.schemas:
                self.skipped['channel without its schema'] += 1
                return
            name, encoding, data = self.schemas[sid]
            if cid not in self.channels:
                self.order.append(cid)
            self.channels[cid] = _Channel(topic, name, data, encoding,
                                          fields.get('offered_qos_profiles', ''))
        elif op == OP_MESSAGE:
            cid, _seq, log_time, _pub = body.uint(2), body.uint(4), body.uint(8), body.uint(8)
            if cid not in self.channels:
                self.skipped['message on an unknown channel'] += 1
                return
            self.messages.append((cid, log_time, bytes(body.take(body.end - body.pos))))

    def chunk(self, body: _Reader) -> None:
        body.uint(8), body.uint(8)                    # message start and end time
        size, _crc = body.uint(8), body.uint(4)
        compression = body.string()
        data = _decompress(bytes(body.take(body.uint(8))), compression, size)
        if len(data) != size:
            raise ValueError(f'chunk of {len(data)} bytes, its header says {size}')
        view = memoryview(data)
        pos = 0
        for op, start, stop in _records(view, 0, len(view)):
            self.inner(op, _Reader(view, start, stop))
            pos = stop
        if pos != len(view):
            raise ValueError('a record runs past its chunk')

    def run(self) -> tuple[int, str]:
        """Scan the file; (bytes read as complete records, why the scan stopped)."""
        buf = self.buf
        if bytes(buf[:8]) != MAGIC:
            raise RecoveryError('not an MCAP file (no MCAP magic at its start)')
        pos, end = 8, len(buf)
        for op, start, stop in _records(buf, 8, end):
            if op in (OP_DATA_END, OP_FOOTER):
                return stop, 'end of data'
            if op == 0:      # no MCAP record has opcode 0: zeros where the data stopped
                return pos, f'zeros at byte {pos} (no record; the data stopped there)'
            # a chunk or record that does not parse is damage: keep what came before it
            snapshot = (len(self.messages), dict(self.schemas), dict(self.channels),
                        list(self.order))
            try:
                if op == OP_HEADER:
                    profile = _Reader(buf, start, stop).string()
                    if profile != 'ros2':
                        raise RecoveryError(f"MCAP profile {profile!r}, not 'ros2': not a "
                                            'rosbag2 bag')
                elif op == OP_CHUNK:
                    self.chunk(_Reader(buf, start, stop))
                else:
                    self.inner(op, _Reader(buf, start, stop))
            except RecoveryError:
                raise
            except Exception as exc:   # IndexError, UnicodeError, ValueError, zstd's
                n, self.schemas, self.channels, self.order = snapshot
                del self.messages[n:]
                if op != OP_CHUNK:
                    return pos, f'a damaged record at byte {pos} ({exc})'
                # its record's length is outside it: the next record starts after it
                self.skipped[f'damaged chunk at byte {pos} ({exc}): its messages lost'] += 1
            pos = stop
        if pos == end:
            return pos, 'the end of the file (no summary: the writer was not closed)'
        return pos, (f'a record cut short at byte {pos} of {end} (the writer was not '
                     'closed)')


def _qos(channel: _Channel) -> list:
    """The channel's offered QoS profiles, as rosbags reads them ([] if none or unreadable:
    a replay then offers the player's defaults)."""
    from rosbags.rosbag2.metadata import parse_qos
    try:
        return parse_qos(channel.qos)
    except Exception:   # noqa: BLE001 - rosbags raises its own types for bad YAML
        return []


def mcap_file_of(bag: Path) -> Path:
    """The one ``.mcap`` file of bag folder ``bag`` (or ``bag`` itself when a file)."""
    if not bag.exists():
        raise RecoveryError(f'{bag}: no such bag')
    if bag.is_file():
        return bag
    files = sorted(bag.glob('*.mcap'))
    if not files:
        if any(bag.glob('*.db3')):
            raise RecoveryError(f'{bag}: a sqlite3 bag, which recover_bag cannot read: '
                                'only MCAP bags are recovered')
        raise RecoveryError(f'{bag}: no .mcap file in the folder')
    if len(files) > 1:
        raise RecoveryError(f'{bag}: {len(files)} .mcap files; give the one to recover')
    return files[0]


def recover_bag(bag, out) -> Recovered:
    """Write the complete records of the MCAP bag ``bag`` (a folder or its .mcap file) to
    the new bag folder ``out`` (which must not exist).  ``bag`` is only read.

    Raises:
        RecoveryError: ``bag`` is not an MCAP rosbag2 bag, ``out`` exists, or nothing
            (no complete message) can be recovered.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
    from rosbags.typesys import Stores, get_typestore, get_types_from_idl, get_types_from_msg

    source, out = mcap_file_of(Path(bag)), Path(out)
    if out.exists():
        raise RecoveryError(f'--out {out}: exists; a bag is never overwritten')
    folder = Path(bag) if Path(bag).is_dir() else source.parent   # a bag's file: its folder
    if out.resolve().is_relative_to(folder.resolve()):
        raise RecoveryError(f'--out {out}: inside the bag folder {folder}, which is only '
                            'read (and holds one bag); give a folder outside it')
    data = source.read_bytes()
    if len(data) < len(MAGIC) and MAGIC.startswith(data):
        raise RecoveryError(f'{source}: no complete message to recover (the file holds '
                            f'{len(data)} bytes: {_CHUNKS})')
    scan = _Scan(memoryview(data))
    try:
        used, stopped = scan.run()
    except RecoveryError as exc:
        raise RecoveryError(f'{source}: {exc}') from None
    if not scan.messages:
        raise RecoveryError(f'{source}: no complete message to recover (the scan stopped '
                            f'at {stopped}: {_CHUNKS})')
    store = get_typestore(Stores.ROS2_JAZZY)
    for cid in scan.order:      # the types the store does not know, from the bag's own text
        ch = scan.channels[cid]
        if ch.msgtype in store.fielddefs:
            continue
        try:
            store.register(get_types_from_idl(ch.msgdef) if ch.encoding == 'ros2idl'
                           else get_types_from_msg(ch.msgdef, ch.msgtype))
        except Exception as exc:    # rosbags' parsers raise their own types
            raise RecoveryError(f'{source}: topic {ch.topic}: message type {ch.msgtype} is '
                                f'not a Jazzy type and its definition does not parse '
                                f'({type(exc).__name__}: {exc})') from None
    try:   # rosbags refuses a folder made since the check above (another run's)
        writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
    except WriterError:
        raise RecoveryError(f'--out {out}: exists; a bag is never overwritten') from None
    except OSError as exc:
        raise RecoveryError(f'--out {out}: cannot be made ({exc})') from None
    counts: Counter = Counter()
    conns = {}
    try:
        for cid in scan.order:
            ch = scan.channels[cid]
            same = next((c for c in conns.values()      # one topic and type, two channels
                         if (c.topic, c.msgtype) == (ch.topic, ch.msgtype)), None)
            conns[cid] = same or writer.add_connection(ch.topic, ch.msgtype, typestore=store,
                                                       offered_qos_profiles=_qos(ch))
        for cid, stamp, raw in scan.messages:
            writer.write(conns[cid], stamp, raw)
            counts[scan.channels[cid].topic] += 1
    finally:
        writer.close()
    stamps = [s for _c, s, _d in scan.messages]
    return Recovered(source, out, len(scan.messages), dict(counts), used, len(data), stopped,
                     min(stamps), max(stamps), scan.skipped)


@stops_on_ctrl_c('recover_bag')
def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='recover_bag', description=__doc__.splitlines()[0],
                                epilog='The damaged bag is only read; see docs/INTERFACES.md '
                                       '("Bags").')
    p.add_argument('bag', type=Path, help='the unclosed bag folder (or its .mcap file)')
    p.add_argument('--out', type=Path, help='the new bag folder (must not exist; default: '
                                            '<bag>_recovered)')
    args = p.parse_args(argv)
    folder = args.bag.resolve()          # '.' and '..' have names once resolved
    folder = folder.parent if folder.is_file() else folder
    out = args.out or folder.with_name(folder.name + '_recovered')
    try:
        r = recover_bag(args.bag, out)
    except RecoveryError as exc:
        error('recover_bag', str(exc))
        return 2
    span = (r.last_stamp_ns - r.first_stamp_ns) / 1e9
    print(f'{r.source}: {r.messages} messages on {len(r.topics)} topics, {span:.1f} s of '
          f'stamps; {r.bytes_used} of {r.file_bytes} bytes read; the scan stopped at '
          f'{r.stopped}')
    for topic, n in sorted(r.topics.items()):
        print(f'  {topic}: {n}')
    for why, n in sorted(r.skipped.items()):
        print(f'  skipped: {n} {why}')
    print(f'wrote {r.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
