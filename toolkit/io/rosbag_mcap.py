"""The messages of a rosbag2 bag's MCAP storage, streamed without copies.

rosbags' MCAP reader copies a message's bytes about three times on their way out (the chunk
read, a BytesIO of it, one read per record): for a 5 MB PointCloud2 a good part of the time
the message takes. Here a large chunk (a point cloud's) is mapped from the page cache, a
small one read into a buffer of its own, a compressed one (zstd, lz4) decompressed once, and
each message is a memoryview of that memory, which lasts as long as some message of it is
in use (memory stays bounded by the chunks in use, whatever the bag's size).

The messages, their order and their errors are those of rosbags' reader over the same bag
(rosbags.rosbag2.storage_mcap.McapReader.messages): by log time, then by the chunk's place
in the file, then in the chunk's own order; storage files one after the other; a chunk that
cannot be read raises rosbags' ReaderError when the stream reaches it. The bag stays opened
by rosbags (its connections and message definitions are rosbags'); this module reads the
MCAP files' chunk indexes with the mcap package. It takes rosbag2 MCAP storage with chunk
indexes in its summary (what ros2 bag record and rosbags write), uncompressed or compressed
by chunk or by file; for anything else (sqlite3, ROS 1, an MCAP without summary or chunks,
per-message compression) `messages` returns None and rosbags' own reader is the way.
"""
from __future__ import annotations

import heapq
import mmap
import os
import struct
from pathlib import Path
from typing import Iterator

from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Connection
from rosbags.rosbag2 import Reader as Reader2
from rosbags.rosbag2 import ReaderError
from rosbags.rosbag2.reader import DirectoryReader
from rosbags.rosbag2.storage_mcap import McapReader, decompress

__all__ = ["messages"]

MESSAGE = 0x05  # MCAP opcode of a Message record
CRC_AT = 9 + 24  # a Chunk record's uncompressed CRC: after opcode, length and three uint64
RECORDS_AT = 9 + 40  # its records, plus the compression string's length: after the CRC, the
# string's length (uint32) and the records' length (uint64)
SIZE = struct.Struct("<Q")
MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
MAP_FROM = 1 << 20  # bytes: a chunk this large is mapped, a smaller one (TF, CameraInfo) read
POPULATE = getattr(mmap, "MAP_POPULATE", 0)  # Linux: the pages mapped in one call, not one fault each


def messages(reader: AnyReader, connections: list[Connection], start: int | None = None,
             stop: int | None = None) -> Iterator[tuple[Connection, int, memoryview]] | None:
    """(connection, log time ns, memoryview of the message's CDR bytes) of the messages of
    `connections` with start <= log time < stop, as reader.messages(connections, start,
    stop) yields them; None when the bag is not MCAP storage this source reads."""
    files = _storage_files(reader, connections)
    if files is None:
        return None
    sources = []
    for path, channels in files:
        chunks = _chunk_indexes(path)
        if chunks is None:
            return None
        sources.append((path, channels, chunks))
    return _stream(sources, start, stop)


def _storage_files(reader: AnyReader, connections: list[Connection]) -> list[tuple[Path, dict]] | None:
    """[(MCAP file, {channel id: connection})] of the bag rosbags opened, in rosbags' order."""
    try:
        (bag,) = reader.readers
        if not isinstance(bag, Reader2):
            return None
        storage = bag.storage
        if isinstance(storage, McapReader):  # an .mcap file alone: its channels are the connections
            return [(Path(storage.path), {c.id: c for c in connections})]
        # Per-message compression is rosbags' to undo; a bag compressed per file rosbags has
        # decompressed into files of its own at opening, which are read here like any.
        if (not isinstance(storage, DirectoryReader) or storage.metadata.compression_mode == "message"
                or not all(isinstance(s, McapReader) for s in storage.storages)):
            return None
        # A storage file's channel is the bag's connection of the same topic, type,
        # serialisation, QoS and type hash (rosbags' DirectoryReader.messages).
        return [(Path(s.path), {x.id: y for x in s.connections
                                if (y := next((y for y in connections if _same(x, y)), None)) is not None})
                for s in storage.storages]
    except (AttributeError, ValueError, TypeError):  # another rosbags than this module knows
        return None


def _same(x: Connection, y: Connection) -> bool:
    return (y.topic == x.topic and y.msgtype == x.msgtype and y.ext == x.ext
            and (not x.digest or not y.digest or y.digest == x.digest))


def _chunk_indexes(path: Path) -> list | None:
    """The chunk indexes of an MCAP file's summary, or None (no summary, no chunk, unreadable)."""
    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except Exception:  # the mcap package's own error, or I/O: rosbags reads (or refuses) the file
        return None
    if summary is None or not summary.chunk_indexes:
        return None
    return list(summary.chunk_indexes)


def _channel_counts(ci) -> dict[int, int]:
    """{channel id: messages} of a chunk, from the sizes of its message index records (as
    rosbags counts them: a record is 15 bytes of head and 16 a message)."""
    by_offset = sorted((off, cid) for cid, off in ci.message_index_offsets.items())
    ends = [off for off, _ in by_offset] + [ci.chunk_start_offset + ci.chunk_length + ci.message_index_length]
    return {cid: size // 16 for (off, cid), end in zip(by_offset, ends[1:]) if (size := end - off - 15)}


def _stream(sources: list, start: int | None, stop: int | None) -> Iterator[tuple[Connection, int, memoryview]]:
    for path, channels, chunks in sources:
        if not channels:
            continue
        with open(path, "rb", buffering=0) as f:
            wanted = [ci for ci in chunks
                      if (start is None or start < ci.message_end_time + 1)
                      and (stop is None or ci.message_start_time < stop)
                      and any(_channel_counts(ci).get(cid, 0) for cid in channels)]
            # Each chunk's stream starts with a marker at its first log time, so a chunk is
            # read when the merge reaches it: a chunk or two in memory, whatever the bag's size.
            streams = [_chunk_messages(f, ci, channels,
                                       ci.message_start_time if start is None else start,
                                       ci.message_end_time + 1 if stop is None else stop) for ci in wanted]
            for log_ns, _offset, con, data in heapq.merge(*streams, key=lambda m: (m[0], m[1])):
                if con is not None:
                    yield con, log_ns, data


def _chunk_messages(f, ci, channels: dict, lo: int, hi: int) -> Iterator[tuple]:
    """(log time, chunk offset, connection, data) of a chunk's messages of `channels` with
    lo <= log time < hi, sorted by log time (stably: the chunk's order among equal times),
    after the marker (first log time, 0, None, None)."""
    yield ci.message_start_time, 0, None, None
    records = _chunk_records(f, ci)
    found = []
    pos, end = 0, ci.uncompressed_size
    while pos < end:
        op = records[pos]
        size = _unpack(SIZE, records, pos + 1)[0]
        body = pos + 9
        if body + size > len(records):
            raise ReaderError(f"Truncated record at offset {body} of the chunk at {ci.chunk_start_offset}: "
                              f"expected {size} bytes, got {len(records) - body}.")
        if op == MESSAGE:
            channel, _seq, log_ns, _pub = _unpack(MESSAGE_HEAD, records, body, size)
            if lo <= log_ns < hi and channel in channels:
                found.append((log_ns, ci.chunk_start_offset, channels[channel],
                              records[body + MESSAGE_HEAD.size:body + size]))
        pos = body + size
    found.sort(key=lambda m: m[0])
    yield from found


def _unpack(fmt: struct.Struct, buf: memoryview, at: int, size: int | None = None) -> tuple:
    if at + fmt.size > len(buf) or (size is not None and fmt.size > size):
        raise ReaderError(f"Truncated record at offset {at}: expected {fmt.size} bytes.")
    return fmt.unpack_from(buf, at)


def _chunk_records(f, ci) -> memoryview:
    """The uncompressed records of a chunk: a view of the file's bytes (no compression) or of
    the decompressed bytes, checked against the index's size and the chunk's CRC as rosbags does."""
    at = ci.chunk_start_offset + CRC_AT
    head = RECORDS_AT - CRC_AT + len(ci.compression)
    size = head + ci.compressed_size
    have = os.fstat(f.fileno()).st_size - at
    if have < size:
        raise ReaderError(f"Truncated record at offset {at}: expected {size} bytes, got {max(have, 0)}.")
    view = _mapped(f, at, size) if size >= MAP_FROM else _read(f, at, size)
    crc = struct.unpack_from("<I", view, 0)[0]
    return memoryview(decompress(view[head:], ci.compression, ci.uncompressed_size, crc))


def _mapped(f, at: int, size: int) -> memoryview:
    """size bytes of f from at, mapped: the page cache's own pages, never copied (a large
    chunk: a point cloud's). The mapping lasts while a view of it does. The file is not
    expected to shrink meanwhile (a bag being recorded only grows)."""
    base = at - at % mmap.ALLOCATIONGRANULARITY
    mapped = mmap.mmap(f.fileno(), at + size - base, flags=mmap.MAP_SHARED | POPULATE, prot=mmap.PROT_READ,
                       offset=base)
    return memoryview(mapped)[at - base:at - base + size]


def _read(f, at: int, size: int) -> memoryview:
    buf = memoryview(bytearray(size))
    f.seek(at)
    got = 0
    while got < size:
        n = f.readinto(buf[got:])
        if not n:
            raise ReaderError(f"Truncated record at offset {at + got}: expected {size - got} more bytes.")
        got += n
    return buf
