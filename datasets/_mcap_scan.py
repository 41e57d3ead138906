"""A damage-tolerant walk over the records of an MCAP file.

``mcap``'s own readers either seek to the summary (which a killed writer never
wrote) or stop at the first bad byte. A survey that took an hour to record
deserves better: this walk reads the file front to back, checks every chunk
against its CRC, and when a record is damaged it skips forward to the next
chunk that checks out, so a damaged chunk costs only its own messages and a
truncated file keeps everything before the cut. What was skipped is listed in
:attr:`McapScan.damage`.

Records are parsed with ``mcap.records`` from byte slices whose length is
known, so a corrupt length field can never make the reader allocate or wait
for more than the file holds.
"""

from __future__ import annotations

import mmap
import os
import struct
import zlib
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Iterator

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from ..errors import UserError

MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
_PREFIX = 9  # opcode (1 byte) + record length (8 bytes)
# Above this a chunk's declared uncompressed size is taken as corruption.
_MAX_CHUNK_BYTES = 2 * 2**30

_RECORD_TYPES = {
    Opcode.HEADER: Header, Opcode.FOOTER: Footer, Opcode.SCHEMA: Schema,
    Opcode.CHANNEL: Channel, Opcode.MESSAGE: Message, Opcode.CHUNK: Chunk,
    Opcode.MESSAGE_INDEX: MessageIndex, Opcode.CHUNK_INDEX: ChunkIndex,
    Opcode.ATTACHMENT: Attachment, Opcode.ATTACHMENT_INDEX: AttachmentIndex,
    Opcode.STATISTICS: Statistics, Opcode.METADATA: Metadata,
    Opcode.METADATA_INDEX: MetadataIndex, Opcode.SUMMARY_OFFSET: SummaryOffset,
    Opcode.DATA_END: DataEnd,
}
# Records that may appear inside a chunk.
_CHUNK_CONTENT = (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE)


@dataclass(frozen=True)
class Damage:
    """A stretch of the file that could not be read.

    Attributes
    ----------
    offset : int
        Byte offset of the first unreadable byte.
    length : int
        Number of bytes skipped.
    reason : str
        What was wrong (``"chunk CRC mismatch"``, ``"file ends inside a record"``, ...).
    """

    offset: int
    length: int
    reason: str

    def describe(self) -> str:
        return f"{self.reason} at byte {self.offset} ({self.length} bytes skipped)"


def _parse(opcode: int, body: bytes) -> McapRecord:
    """Parse one record body of known length; raise on any inconsistency."""
    stream = ReadDataStream(BytesIO(body))
    cls = _RECORD_TYPES[opcode]
    record = cls.read(stream, len(body)) if opcode == Opcode.MESSAGE else cls.read(stream)
    if stream.count > len(body):  # pragma: no cover - BytesIO cannot overrun
        raise ValueError("record longer than its length field")
    return record


def _decompress(chunk: Chunk) -> bytes:
    """The chunk's records as bytes, checked against its size and CRC."""
    if chunk.uncompressed_size > _MAX_CHUNK_BYTES:
        raise ValueError(f"implausible uncompressed size {chunk.uncompressed_size}")
    if chunk.compression == "zstd":
        import zstandard

        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = bytes(chunk.data)
    else:
        raise ValueError(f"unknown chunk compression {chunk.compression!r}")
    if len(data) != chunk.uncompressed_size:
        raise ValueError("chunk size mismatch")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("chunk CRC mismatch")
    return data


def _chunk_records(data: bytes) -> list[McapRecord]:
    """Schema, channel and message records of a decompressed chunk."""
    records, pos = [], 0
    while pos < len(data):
        if pos + _PREFIX > len(data):
            raise ValueError("chunk ends inside a record")
        opcode = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        end = pos + _PREFIX + length
        if end > len(data):
            raise ValueError("record inside chunk runs past the chunk")
        if opcode in _CHUNK_CONTENT:
            records.append(_parse(opcode, data[pos + _PREFIX:end]))
        pos = end
    return records


class McapScan:
    """Walk an MCAP file record by record, surviving damage.

    Parameters
    ----------
    path : path-like
        The ``.mcap`` file.

    Raises
    ------
    UserError
        When the file cannot be opened, is empty, or does not start with the
        MCAP magic bytes.

    Attributes
    ----------
    damage : list of Damage
        Unreadable stretches met so far by :meth:`records`.
    complete : bool
        True once the footer and closing magic were read (the writer finished).
    size : int
        File size in bytes.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.damage: list[Damage] = []
        self.complete = False
        try:
            with open(self.path, "rb") as f:
                self.size = os.fstat(f.fileno()).st_size
                if self.size < len(MAGIC):
                    raise UserError(f"{self.path}: not an MCAP file ({self.size} bytes); "
                                    "record the session again or give another file")
                self._data = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
        except OSError as exc:
            raise UserError(f"{self.path}: cannot read ({exc.strerror})") from exc
        if self._data[:len(MAGIC)] != MAGIC:
            self.close()
            raise UserError(f"{self.path}: not an MCAP file (no MCAP magic at the start); "
                            "give a .mcap file or a rosbag2 folder")

    def close(self) -> None:
        self._data.close()

    def __enter__(self) -> "McapScan":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def lost_bytes(self) -> int:
        """Bytes of the file that could not be read."""
        return sum(d.length for d in self.damage)

    def records(self) -> Iterator[McapRecord]:
        """Yield every intact record in file order; chunks are opened into their records.

        Damaged stretches are skipped and noted in :attr:`damage`. Index and
        summary records are yielded too; a caller picks what it needs.
        """
        data, size, pos = self._data, self.size, len(MAGIC)
        while pos < size:
            record, end, reason = self._record_at(pos)
            if reason:
                nxt = self._next_chunk(pos + 1)
                self.damage.append(Damage(pos, (nxt if nxt is not None else size) - pos, reason))
                if nxt is None:
                    return
                pos = nxt
                continue
            if isinstance(record, Chunk):
                try:
                    yield from _chunk_records(_decompress(record))
                except Exception as exc:  # noqa: BLE001 - any failure marks the chunk damaged
                    self.damage.append(Damage(pos, end - pos, f"damaged chunk ({exc})"))
            elif record is not None:
                yield record
            pos = end
            if isinstance(record, Footer):
                if data[pos:pos + len(MAGIC)] == MAGIC:
                    self.complete = True
                else:
                    self.damage.append(Damage(pos, size - pos, "bad closing magic"))
                return

    def _record_at(self, pos: int) -> tuple[McapRecord | None, int, str]:
        """Parse the record at ``pos``.

        Returns ``(record, end, "")``; ``(None, end, "")`` for a record of a
        reserved extension opcode (skipped, as the spec says); ``(None, pos,
        reason)`` when the bytes at ``pos`` are not a readable record.
        """
        if pos + _PREFIX > self.size:
            return None, pos, "file ends inside a record"
        opcode = self._data[pos]
        (length,) = struct.unpack_from("<Q", self._data, pos + 1)
        end = pos + _PREFIX + length
        known = opcode in _RECORD_TYPES
        if end > self.size:
            return None, pos, "file ends inside a record" if known else f"invalid opcode 0x{opcode:02x}"
        if not known:
            if opcode >= 0x80:
                return None, end, ""
            return None, pos, f"invalid opcode 0x{opcode:02x}"
        body = self._data[pos + _PREFIX:end]
        try:
            record = _parse(opcode, body)
        except Exception as exc:  # noqa: BLE001 - a record that does not parse is damage
            return None, pos, f"damaged {_RECORD_TYPES[opcode].__name__} record ({type(exc).__name__})"
        if opcode == Opcode.ATTACHMENT:
            (crc,) = struct.unpack_from("<I", body, len(body) - 4)
            if crc and zlib.crc32(body[:-4]) != crc:
                return None, pos, "attachment CRC mismatch"
        return record, end, ""

    def _plausible_chunk(self, body: int, length: int) -> bool:
        """Cheap test of a chunk header at ``body`` before anything is copied or decompressed."""
        fixed = 8 + 8 + 8 + 4 + 4  # start/end time, uncompressed size, CRC, compression length
        if length < fixed + 8 or body + fixed > self.size:
            return False
        start, end, uncompressed, _crc, name_len = struct.unpack_from("<QQQII", self._data, body)
        if start > end or uncompressed > _MAX_CHUNK_BYTES or name_len > 4:
            return False
        name = self._data[body + fixed:body + fixed + name_len]
        if name not in (b"", b"zstd", b"lz4") or body + fixed + name_len + 8 > self.size:
            return False
        (records,) = struct.unpack_from("<Q", self._data, body + fixed + name_len)
        return records <= length - fixed - name_len - 8

    def _next_chunk(self, start: int) -> int | None:
        """Offset of the next chunk record at or after ``start`` that decodes and checks out."""
        data, size, pos = self._data, self.size, start
        while True:
            pos = data.find(bytes([Opcode.CHUNK]), pos)
            if pos < 0 or pos + _PREFIX > size:
                return None
            (length,) = struct.unpack_from("<Q", data, pos + 1)
            if pos + _PREFIX + length <= size and self._plausible_chunk(pos + _PREFIX, length):
                try:
                    _chunk_records(_decompress(_parse(Opcode.CHUNK, data[pos + _PREFIX:pos + _PREFIX + length])))
                    return pos
                except Exception:  # noqa: BLE001 - not a chunk after all; keep looking
                    pass
            pos += 1
