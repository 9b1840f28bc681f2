"""The complete messages of a rosbag2 MCAP file that ends early (a recording cut short).

A recorder killed or out of disk leaves an MCAP without its summary and footer, often cut
inside a record. rosbags then refuses the whole file (its reader starts at the footer); here
the file is read from its start instead, record by record, as far as its records are whole:
`TruncatedMcapReader` is rosbags' MCAP storage reader (the same connections, message
definitions, messages and errors) whose data section ends where the last whole top-level
record does, or at the DataEnd record when only the summary is cut. Its messages are those
of rosbags' reading of an MCAP without summary (McapReader.messages_scan): in the file's
order, which must be time order (what a recorder writes). Of a chunk the file ends inside,
the whole records are read when it is uncompressed (unchecked: its CRC covers the whole
chunk), and none when it is compressed (a cut compressed stream does not decode).

`open_truncated` opens a bag (an .mcap file, or a rosbag2 folder with MCAP storage) with this
reader; `truncation` words, in one line, where its files end and how many whole messages
they hold. A file that ends inside its header (the first 8 + 9 + profile bytes) has nothing
to read: rosbags' ReaderError saying so.

sqlite3 storage cut short is not read: SQLite finds the database malformed from its first
query on (the B-tree pages that lead to the messages are written late, near the end of the
file), and reading what is left needs a page-by-page recovery the sqlite3 module does not
have. `sqlite_cut` tells such a file by its header (page size, page count), so that the one
line says the file is cut rather than "malformed".
"""
from __future__ import annotations

import io
import os
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import ReaderError
from rosbags.rosbag2.reader import DirectoryReader
from rosbags.rosbag2.storage_mcap import MAXSIZE, McapReader

__all__ = ["TruncatedMcapReader", "open_truncated", "truncation", "sqlite_cut"]

MAGIC = b"\x89MCAP0\r\n"
FOOTER_SIZE = 9 + 8 + 4  # a Footer record: opcode, length, summary start, summary offset start, CRC
HEADER, CHUNK, DATA_END = 0x01, 0x06, 0x0F
# MCAP opcodes of the records a cut can fall in, as the line that reports it names them.
RECORDS = {0x02: "footer", 0x03: "schema", 0x04: "channel", 0x05: "message", 0x06: "chunk",
           0x07: "message index", 0x08: "chunk index", 0x09: "attachment", 0x0A: "attachment index",
           0x0B: "statistics", 0x0C: "metadata", 0x0D: "metadata index", 0x0E: "summary offset",
           0x0F: "data end"}


class TruncatedMcapReader(McapReader):
    """rosbags' MCAP reader, for a whole file or one that ends early (see the module docstring).

    cut: None for a whole file (read by rosbags' own opening), else (where the file ends, in
    words: "ends inside a chunk at byte 1234 of 2000"; whether its data section is whole, the
    summary alone cut)."""

    cut: tuple[str, bool] | None = None

    def _open(self) -> None:
        assert self.bio
        size = os.fstat(self.bio.fileno()).st_size
        self.bio.seek(max(0, size - len(MAGIC)))
        whole = size >= 2 * len(MAGIC) + FOOTER_SIZE and self.bio.read(len(MAGIC)) == MAGIC
        self.bio.seek(0)
        if whole:
            super()._open()
            return
        data_start = self._header(size)
        self.data_end, self.cut = self._data_end(data_start, size)
        self.data_start = data_start
        inside = self._whole_chunk_records(self.data_end, size)
        if inside is not None:
            # The whole records of the chunk the file ends inside, read as if they followed
            # the chunks before it (MCAP allows schemas, channels and messages outside chunks).
            self.bio = _Spliced(self.bio, [(0, self.data_end), inside])
            self.data_end += inside[1] - inside[0]
        self.meta_scan()
        stats = self.statistics
        assert stats is not None
        # What rosbags' opening makes of the statistics (McapReader._open).
        self.connections = [x._replace(msgcount=stats.channel_message_counts.get(x.id, 0)) for x in self.connections]
        n = stats.message_count
        self.metadata = self.metadata._replace(
            duration=stats.end_time - stats.start_time + 1 if n else 0, start_time=stats.start_time if n else MAXSIZE,
            end_time=stats.end_time + 1 if n else 0, message_count=n)

    def _header(self, size: int) -> int:
        """The offset after the magic and the Header record; ReaderError when they are not whole."""
        if size == 0:
            raise ReaderError(f"File {str(self.path)!r} seems to be empty.")
        head = self.bio.read(len(MAGIC) + 9)
        if not MAGIC.startswith(head[:len(MAGIC)]):
            raise ReaderError("File magic is invalid.")
        length = int.from_bytes(head[len(MAGIC) + 1:], "little") if len(head) == len(MAGIC) + 9 else None
        if length is None or len(MAGIC) + 9 + length > size:
            raise ReaderError(f"The file ends inside its MCAP header, at byte {size}: it holds no record.")
        if head[len(MAGIC)] != HEADER:
            raise ReaderError("Unexpected record.")
        profile = self.bio.read(length)
        n = int.from_bytes(profile[:4], "little")
        if profile[4:4 + n] != b"ros2":
            raise ReaderError("Profile is not ros2.")
        return len(MAGIC) + 9 + length

    def _whole_chunk_records(self, at: int, size: int) -> tuple[int, int] | None:
        """(start, end) in the file of the whole records of an uncompressed chunk that starts
        at `at` and that the file ends inside, or None (no such chunk, a compressed one)."""
        self.bio.seek(at)
        head = self.bio.read(9 + 28 + 4)
        if len(head) < 9 + 28 + 4 or head[0] != CHUNK or int.from_bytes(head[37:41], "little") != 0:
            return None
        start = pos = at + len(head) + 8  # after the compression's empty string, the records' length
        while pos + 9 <= size:
            self.bio.seek(pos)
            record = self.bio.read(9)
            if pos + 9 + int.from_bytes(record[1:], "little") > size:
                break
            pos += 9 + int.from_bytes(record[1:], "little")
        return (start, pos) if pos > start else None

    def _data_end(self, pos: int, size: int) -> tuple[int, tuple[str, bool]]:
        """(end of the whole records from pos, the cut) of a file without its footer."""
        while pos < size:
            self.bio.seek(pos)
            head = self.bio.read(9)
            if len(head) < 9:
                return pos, (f"ends inside a record's head at byte {pos} of {size}", False)
            op, length = head[0], int.from_bytes(head[1:], "little")
            if op == DATA_END:  # the data section is whole: the summary is what was cut
                return pos, (f"ends inside its summary, after byte {pos} of {size}", True)
            if pos + 9 + length > size:
                what = RECORDS.get(op, f"record of opcode {op:#x}")
                return pos, (f"ends inside a {what} record at byte {pos} of {size}", False)
            pos += 9 + length
        return pos, (f"ends after byte {pos} without its summary", False)


def open_truncated(path: Path, typestore) -> AnyReader | None:
    """An opened AnyReader over the bag at path whose MCAP storage files are read by
    TruncatedMcapReader; None for a bag of other storage. Raises what rosbags raises when
    even so the bag cannot be opened."""
    reader = AnyReader([path], default_typestore=typestore)
    (bag,) = reader.readers
    storage = getattr(bag, "storage", None)
    if isinstance(storage, DirectoryReader):
        # The folder's storage files by this reader (an instance's plugins, not the class's).
        storage.STORAGE_PLUGINS = {**DirectoryReader.STORAGE_PLUGINS, "mcap": TruncatedMcapReader}
    elif isinstance(storage, McapReader):
        bag.storage = TruncatedMcapReader(storage.path)
    else:
        return None
    reader.open()
    return reader


def truncation(reader: AnyReader) -> str | None:
    """One line saying where the bag's MCAP files end and how many whole messages they hold,
    or None when none of them was cut."""
    storages = []
    for bag in reader.readers:
        s = getattr(bag, "storage", None)
        storages += getattr(s, "storages", [s])
    files = [s for s in storages if isinstance(s, TruncatedMcapReader)]
    cut = [s for s in files if s.cut is not None]
    if not cut:
        return None
    n = sum(s.metadata.message_count for s in files)
    where = "; ".join(f"{Path(s.path).name} {s.cut[0]}" for s in cut)
    rest = "every message was read" if all(s.cut[1] for s in cut) else "the messages before the cut were read"
    return f"{reader.paths[0]}: truncated after {n} complete message{'' if n == 1 else 's'} ({where}); {rest}"


def sqlite_cut(path: Path) -> str | None:
    """"NAME has S of the B bytes its header gives" for the first sqlite3 storage file of
    the bag at path (a .db3, or a rosbag2 folder of them) shorter than its header says, or None."""
    files = [path] if path.suffix == ".db3" else sorted(path.glob("*.db3")) if path.is_dir() else []
    for f in files:
        with open(f, "rb") as fh:
            head = fh.read(100)
        size = f.stat().st_size
        if not head.startswith(b"SQLite format 3\x00"[:len(head)]) or not head:
            continue
        if len(head) < 100:
            return f"{f.name} ends inside its sqlite header, at byte {size}"
        page = int.from_bytes(head[16:18], "big")
        page = 65536 if page == 1 else page
        # The page count at 28 holds when the change counter at 24 matches the one at 92.
        pages = int.from_bytes(head[28:32], "big") if head[24:28] == head[92:96] else 0
        if size < pages * page or size % page:
            return f"{f.name} has {size} of the {max(pages * page, size + page - size % page)} bytes its header gives"
    return None


class _Spliced(io.RawIOBase):
    """Ranges [(start, end)] of a binary file read as one file (read, seek, tell)."""

    def __init__(self, f, parts: list[tuple[int, int]]):
        super().__init__()
        self.f, self.parts, self.pos = f, parts, 0
        self.size = sum(b - a for a, b in parts)

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def seek(self, offset: int, whence: int = 0) -> int:
        base = {0: 0, 1: self.pos, 2: self.size}[whence]
        self.pos = max(0, base + offset)
        return self.pos

    def tell(self) -> int:
        return self.pos

    def readinto(self, buf) -> int:
        view, got, at = memoryview(buf), 0, 0
        for a, b in self.parts:  # at: where part (a, b) starts in the spliced file
            lo = self.pos + got - at
            if 0 <= lo < b - a and got < len(view):
                want = min(b - a - lo, len(view) - got)
                self.f.seek(a + lo)
                n = self.f.readinto(view[got:got + want]) or 0
                got += n
                if n < want:  # the file is shorter than its parts: what was read
                    break
            at += b - a
        self.pos += got
        return got

    def close(self) -> None:
        self.f.close()
        super().close()
