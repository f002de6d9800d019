"""Writing MCAP: the recorder's writer, the same file as the `mcap` library's, at a third of
its cost per message.

`mcap.writer.Writer.add_message` is about 5 us of Python per message (a record object, a
BytesIO record builder writing field by field, a message-index object, statistics), which
at 1 kHz and seven messages a sample was most of the recorder process's CPU.
`McapWriter` writes the same records in the same places: a Message is one struct pack
appended to the open chunk, its index entry two ints on a flat list; everything per chunk
or per file (chunks, message indexes, the summary, the footer) goes through the `mcap`
library's own record classes. The output is the `mcap` library's `Writer` output byte for
byte, with its defaults (chunked, zstd level 3, CRCs of chunks and of the
summary, every index, statistics and summary offsets; schemas and channels registered
before the first message go in the first chunk and are repeated in the summary): a test
writes the same calls through both and compares the bytes.

Only what the recorder uses: schemas, channels, metadata, messages, flush, finish (no
attachments). Writes go straight to the stream, so an I/O error (a full disk) raises
from the call that wrote, as the `mcap` library's does.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable
from typing import IO

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

__all__ = ["McapWriter"]

# Bytes of a chunk compressed between two pauses (`McapWriter(pause=...)`): about 0.1 ms
# of zstd level 3 on the project's VM (a 512 KiB chunk in one call took 2.7 ms).
COMPRESS_PIECE = 32 * 1024

MAGIC = b"\x89MCAP0\r\n"
# Message record: opcode, record length, channel id, sequence, log time, publish time.
_MESSAGE = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED = _MESSAGE.size - 9  # the fields after opcode and length: 22 bytes
# MessageIndex record header: opcode, record length, channel id, entries' byte length.
_INDEX = struct.Struct("<BQHI")


class McapWriter:
    """A chunked MCAP writer (the `mcap` library's layout and defaults, see the module).

    `chunk_size`: uncompressed bytes after which a chunk is closed; `compression`
    "zstd" or "" (none). `pause`: called between the COMPRESS_PIECE pieces of a chunk's
    compression and checksum (the recorder's writer process yields the CPU there, so
    that a chunk's few milliseconds of zstd come in bursts of a tenth of one: the same
    bytes, as the pieces go through one zstd frame of the chunk's size)."""

    def __init__(self, stream: IO[bytes], chunk_size: int = 1024 * 1024,
                 compression: str = "zstd", pause: Callable[[], None] | None = None) -> None:
        if compression not in ("zstd", ""):
            raise ValueError(f"compression: 'zstd' or '' expected, not {compression!r}")
        self._stream = stream
        self._pause = pause
        self._chunk_size = chunk_size
        self._compression = compression
        # One compressor for every chunk: `zstandard.compress` makes a new one a call (a
        # third of the compression time for a 512 KiB chunk); same bytes, same level 3.
        self._zstd = zstandard.ZstdCompressor(level=3)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._message_counts: dict[int, int] = {}  # first-message order, as mcap's
        self._start_time = self._end_time = 0  # over the whole file
        self._metadata_count = 0
        self._new_chunk()

    def _new_chunk(self) -> None:
        self._parts: list[bytes] = []  # the open chunk's uncompressed records
        self._size = 0  # their bytes
        self._index: dict[int, list[int]] = {}  # channel id -> [log time, offset, ...]

    def _write(self, builder: RecordBuilder) -> None:
        self._stream.write(builder.end())

    def start(self, profile: str = "", library: str = "") -> None:
        self._stream.write(MAGIC)
        b = RecordBuilder()
        Header(profile, library).write(b)
        self._write(b)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas.append(schema)
        self._chunk_record(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, schema_id=schema_id,
                          metadata=dict(metadata or {}))
        self._channels.append(channel)
        self._chunk_record(channel)
        return channel.id

    def _chunk_record(self, record: Schema | Channel) -> None:
        """A schema or channel record into the open chunk (as mcap's Writer does)."""
        b = RecordBuilder()
        record.write(b)
        data = b.end()
        self._parts.append(data)
        self._size += len(data)
        if self._size > self._chunk_size:
            self._finish_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        b = RecordBuilder()
        Metadata(name=name, metadata=data).write(b)
        record = b.end()
        self._metadata_indexes.append(
            MetadataIndex(offset=self._stream.tell(), length=len(record), name=name))
        self._metadata_count += 1
        self._stream.write(record)

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        """One message into the open chunk (closed once past `chunk_size`). The chunk's
        time range comes from its index when it closes: nothing more per message."""
        n = len(data)
        parts = self._parts
        parts.append(_MESSAGE.pack(5, _MESSAGE_FIXED + n, channel_id, sequence, log_time,
                                   publish_time))
        parts.append(data)
        entries = self._index.get(channel_id)
        if entries is None:
            entries = self._index[channel_id] = []
        entries += (log_time, self._size)
        self._size += _MESSAGE.size + n
        if self._size > self._chunk_size:
            self._finish_chunk()

    def _finish_chunk(self) -> None:
        """Write the open chunk and its message indexes (nothing if it has no message)."""
        if not self._index:
            return
        start = min(min(e[::2]) for e in self._index.values())
        end = max(0, *(max(e[::2]) for e in self._index.values()))
        data = b"".join(self._parts)
        if self._pause is None:
            packed = self._zstd.compress(data) if self._compression else data
            crc = zlib.crc32(data)
        else:
            packed, crc = self._pack_in_pieces(data, self._pause)
        chunk = Chunk(compression=self._compression, data=packed,
                      message_start_time=start, message_end_time=end,
                      uncompressed_crc=crc, uncompressed_size=len(data))
        b = RecordBuilder()
        chunk.write(b)
        record = b.end()
        chunk_offset = self._stream.tell()
        self._stream.write(record)
        index_offset = chunk_offset + len(record)
        offsets: dict[int, int] = {}
        indexes = []
        pos = 0
        counts = self._message_counts
        for channel_id, entries in self._index.items():
            offsets[channel_id] = index_offset + pos
            k = len(entries) // 2
            indexes.append(_INDEX.pack(Opcode.MESSAGE_INDEX, 6 + 16 * k, channel_id, 16 * k))
            indexes.append(struct.pack(f"<{2 * k}Q", *entries))
            pos += _INDEX.size + 16 * k
            counts[channel_id] = counts.get(channel_id, 0) + k
        self._stream.write(b"".join(indexes))
        self._start_time = min(self._start_time, start) if self._chunk_indexes else start
        self._end_time = max(self._end_time, end)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=start, message_end_time=end,
            chunk_start_offset=chunk_offset, chunk_length=len(record),
            message_index_offsets=offsets, message_index_length=pos,
            compression=self._compression, compressed_size=len(packed),
            uncompressed_size=len(data)))
        self._new_chunk()

    def _pack_in_pieces(self, data: bytes, pause: Callable[[], None]) -> tuple[bytes, int]:
        """A chunk's compressed bytes and CRC, COMPRESS_PIECE bytes at a time with `pause`
        between pieces. One zstd frame with the chunk's size pledged, as one-shot
        `compress` writes it: the same bytes (tests/test_mcap_writer.py)."""
        view = memoryview(data)
        crc = 0
        if not self._compression:
            for lo in range(0, len(data), COMPRESS_PIECE):
                crc = zlib.crc32(view[lo:lo + COMPRESS_PIECE], crc)
                pause()
            return data, crc
        z = self._zstd.compressobj(size=len(data))
        out = []
        for lo in range(0, len(data), COMPRESS_PIECE):
            piece = view[lo:lo + COMPRESS_PIECE]
            out.append(z.compress(piece))
            crc = zlib.crc32(piece, crc)
            pause()
        out.append(z.flush())
        return b"".join(out), crc

    def flush(self) -> None:
        """Close the chunk in progress (if it has a message) and flush the stream: what
        is written so far survives a kill of this process. Not an fsync."""
        self._finish_chunk()
        self._stream.flush()

    def finish(self) -> None:
        """The last chunk, DataEnd, the summary and the footer. Does not close the stream."""
        self._finish_chunk()
        b = RecordBuilder()
        DataEnd(0).write(b)
        self._write(b)
        summary_start = self._stream.tell()
        s = RecordBuilder()
        offsets = []

        def group(opcode: Opcode, records) -> None:
            start = s.count
            for r in records:
                r.write(s)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=s.count - start))

        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        group(Opcode.STATISTICS, [Statistics(
            message_count=sum(self._message_counts.values()),
            schema_count=len(self._schemas), channel_count=len(self._channels),
            attachment_count=0, metadata_count=self._metadata_count,
            chunk_count=len(self._chunk_indexes), message_start_time=self._start_time,
            message_end_time=self._end_time,
            channel_message_counts=dict(self._message_counts))])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + s.count
        for offset in offsets:
            offset.write(s)
        summary = s.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start,
                                     summary_offset_start), zlib.crc32(summary))
        self._stream.write(summary)
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
               summary_crc=crc).write(b)
        self._write(b)
        self._stream.write(MAGIC)
