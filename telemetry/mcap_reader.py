"""Reading MCAP recordings back: the one reader of the format, beside its writer.

`telemetry.mcap_recorder` writes; this module reads, for every other part of the
project (`burnout play`, `burnout replay` through `replay.mcap_reader`, the tests):

- `iter_records(path)`: the file's records in order, as a stream (never through its
  summary), so a file cut short still yields every record of its complete chunks. It is
  hardened against damaged input: a record or field length can never make it allocate
  more than the file holds, and a chunk may not claim an uncompressed size out of
  proportion to its compressed one (zstd would allocate it up front).
- `read_messages(path, topics)`: (topic, log time ns, decoded JSON) of every message.
- `read_summary(path)`: schemas, metadata, chunk and message counts of a finished file.
- `recover(path)`: a valid copy of everything up to the last complete chunk of a file
  cut short (docs/mcap-recovery.md).

Every failure on a damaged file is an InputError naming the file and the byte offset.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, cast

from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from sim.errors import InputError

# A chunk may claim at most this many bytes uncompressed beyond RATIO x its compressed
# size: zstd allocates the claimed size up front when the frame does not state its own,
# so a lying chunk header of a few bytes could otherwise ask for gigabytes.
CHUNK_SLACK_BYTES = 16 * 2**20
CHUNK_MAX_RATIO = 250


class _Bounded:
    """A binary file whose `read(n)` never asks for more than is left in it.

    The mcap reader takes record and field lengths from the file; a damaged one (up to
    2^64) would otherwise make the file object allocate that many bytes first."""

    def __init__(self, fh, size: int) -> None:
        self.fh = fh
        self.size = size

    def read(self, n: int = -1) -> bytes:
        left = max(0, self.size - self.fh.tell())
        return self.fh.read(left if n is None or n < 0 else min(n, left))

    def tell(self) -> int:
        return self.fh.tell()

    def seek(self, offset: int, whence: int = 0) -> int:
        return self.fh.seek(offset, whence)


def _open(path: str | Path):
    p = Path(path)
    try:
        return open(p, "rb")
    except OSError as exc:
        raise InputError(f"{p}: cannot open: {exc.strerror}") from None


def iter_records(fh, size: int) -> Iterator[object]:
    """The records of an open file of `size` bytes, in order, chunks opened.

    Raises what the mcap library raises on a damaged record (the caller decides whether
    that ends the read or is reported); a chunk's messages come only once it is whole.
    """
    # mcap's StreamReader annotates its input as a file type although it only calls read()
    # on anything but a path or a RawIOBase (which it would wrap in a read-ahead buffer).
    bounded = cast(IO[bytes], _Bounded(fh, size))
    for rec in StreamReader(bounded, skip_magic=False, emit_chunks=True,
                            validate_crcs=True, record_size_limit=max(size, 1)).records:
        if isinstance(rec, Chunk):
            limit = CHUNK_SLACK_BYTES + CHUNK_MAX_RATIO * len(rec.data)
            if rec.uncompressed_size > limit:
                raise ValueError(f"chunk claims {rec.uncompressed_size} bytes uncompressed "
                                 f"from {len(rec.data)} (limit {limit})")
            yield from breakup_chunk(rec, validate_crc=True)
        else:
            yield rec


def read_messages(path: str | Path, topics: Iterable[str] | None = None) -> list[tuple]:
    """(topic, log_time_ns, decoded JSON) of every message of a whole file, in file order
    (the recorder writes in log-time order). Raises InputError on a damaged file."""
    wanted = None if topics is None else set(topics)
    p = Path(path)
    try:
        return [(topic, log_time_ns, json.loads(data))
                for topic, log_time_ns, data in iter_json_messages(p)
                if wanted is None or topic in wanted]
    except DamagedFileError as exc:
        raise InputError(f"{p}: not a readable MCAP file ({exc})") from None
    except (ValueError, RecursionError) as exc:  # a message that is not JSON
        raise InputError(f"{p}: not a readable MCAP file (a message is not JSON: "
                         f"{str(exc)[:80]})") from None


def read_summary(path: str | Path) -> dict:
    """Schemas (topic -> (encoding, name, schema dict, message encoding)), metadata,
    chunk and message counts of a finished file. InputError if it has no summary."""
    p = Path(path)
    with _open(p) as f:
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
            meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        except Exception as exc:
            raise InputError(f"{p}: not a readable MCAP file ({type(exc).__name__}: "
                             f"{str(exc)[:80]})") from None
    if summary is None:
        raise InputError(f"{p}: no summary (file not finalised; use recover())")
    schemas = {
        ch.topic: (summary.schemas[ch.schema_id].encoding, summary.schemas[ch.schema_id].name,
                   json.loads(summary.schemas[ch.schema_id].data), ch.message_encoding)
        for ch in summary.channels.values()
    }
    return {"schemas": schemas, "metadata": meta,
            "chunks": len(summary.chunk_indexes),
            "message_count": summary.statistics.message_count if summary.statistics else None}


@dataclass(frozen=True)
class Recovered:
    """Result of `recover`: the valid copy written, messages per topic, and why it stopped."""

    path: str
    messages: dict[str, int]
    metadata: dict[str, dict[str, str]]
    stopped_by: str


def recover(path: str | Path, out: str | Path | None = None) -> Recovered:
    """Copy everything up to the last complete chunk of a (possibly truncated) file.

    Reads records in order until the file ends or a record is cut short or corrupt,
    then writes schemas, channels, metadata and the messages of the complete chunks to
    `out` (default: PATH with '.recovered.mcap').
    """
    src = Path(path)
    dst = Path(out) if out is not None else src.with_suffix(".recovered.mcap")
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    metadata: dict[str, dict[str, str]] = {}
    stopped_by = "end of file"
    with _open(src) as fh:
        try:
            for rec in iter_records(fh, src.stat().st_size):
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    messages.append(rec)
                elif isinstance(rec, Metadata):
                    metadata[rec.name] = dict(rec.metadata)
        except Exception as exc:  # truncated or corrupt tail: keep what came before
            stopped_by = f"at byte {fh.tell()}: {type(exc).__name__}: {exc}"[:200]
    counts: dict[str, int] = {}
    with open(dst, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="", library="burnout recover")
        sid_map = {s.id: w.register_schema(s.name, s.encoding, s.data) for s in schemas.values()}
        cid_map = {c.id: w.register_channel(c.topic, c.message_encoding,
                                            sid_map.get(c.schema_id, 0), dict(c.metadata))
                   for c in channels.values()}
        for name, data in metadata.items():
            w.add_metadata(name, data)
        for m in messages:
            if m.channel_id not in cid_map:
                continue
            w.add_message(cid_map[m.channel_id], m.log_time, m.data, m.publish_time,
                          m.sequence)
            topic = channels[m.channel_id].topic
            counts[topic] = counts.get(topic, 0) + 1
        w.finish()
    return Recovered(str(dst), counts, metadata, stopped_by)


def iter_json_messages(path: str | Path) -> Iterator[tuple[str, int, bytes]]:
    """(topic, log_time_ns, raw JSON bytes) of each JSON-encoded message, in file order,
    for readers that tolerate a damaged tail: the damage is raised as `DamagedFileError` after
    every message before it was yielded."""
    p = Path(path)
    channels: dict[int, Channel] = {}
    with _open(p) as fh:
        size = p.stat().st_size
        try:
            for rec in iter_records(fh, size):
                if isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    ch = channels.get(rec.channel_id)
                    if ch is not None and ch.message_encoding == "json":
                        yield ch.topic, rec.log_time, rec.data
        except Exception as exc:
            raise DamagedFileError(f"stopped at byte {fh.tell()} of {size}: "
                              f"{type(exc).__name__}: {str(exc)[:80]}") from None


class DamagedFileError(Exception):
    """A file whose records stop being readable; the message says where and why."""
