"""MCAP recordings with JSON channels (burnout's recorder, or any JSON-encoded MCAP).

The file is read as a stream of records (never through its summary), so a file cut
short still yields every message of its complete chunks; where it stopped is reported
in a warning with the byte offset. Each topic gives one Trace: every numeric field is a
channel (nested objects flattened with '_': ``q_w``), time from a ``t_s`` field when
there is one, else the message log time (ns). Non-numeric fields are skipped.

burnout's own topics get the shared channel names: /imu/gyro ``x_rad_s`` becomes
``gyro_x_rad_s``, /imu/accel ``x_m_s2`` becomes ``accel_x_m_s2``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from mcap.records import Channel, Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

from replay.common import finish
from sim.errors import InputError
from telemetry.trace import Trace

_RENAME = {"/imu/gyro": "gyro_", "/imu/accel": "accel_"}


def _flatten(obj: dict, prefix: str, out: dict[str, float]) -> None:
    for k, v in obj.items():
        if isinstance(v, dict):
            _flatten(v, f"{prefix}{k}_", out)
        elif isinstance(v, bool):
            continue
        elif isinstance(v, float):
            out[prefix + k] = v
        elif isinstance(v, int):  # JSON integers are unbounded; past float range: inf
            out[prefix + k] = float(v) if abs(v) < 2**1023 else (math.inf if v > 0 else
                                                                  -math.inf)
        elif v is None:
            out[prefix + k] = math.nan  # the recorder writes NaN as null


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


# A chunk may claim at most this many bytes uncompressed beyond RATIO x its compressed
# size: zstd allocates the claimed size up front when the frame does not state its own,
# so a lying chunk header of a few bytes could otherwise ask for gigabytes.
CHUNK_SLACK_BYTES = 16 * 2**20
CHUNK_MAX_RATIO = 250


def _records(fh, size: int) -> Iterator[object]:
    """The file's records in order, chunks opened (after the size check above)."""
    for rec in StreamReader(_Bounded(fh, size), skip_magic=False, emit_chunks=True,
                            validate_crcs=True, record_size_limit=size).records:
        if isinstance(rec, Chunk):
            limit = CHUNK_SLACK_BYTES + CHUNK_MAX_RATIO * len(rec.data)
            if rec.uncompressed_size > limit:
                raise ValueError(f"chunk claims {rec.uncompressed_size} bytes uncompressed "
                                 f"from {len(rec.data)} (limit {limit})")
            yield from breakup_chunk(rec, validate_crc=True)
        else:
            yield rec


def read_mcap(path: str | Path, topics: list[str] | None = None) -> dict[str, Trace]:
    """One Trace per JSON topic with numeric fields (all topics, or those in `topics`)."""
    p = Path(path)
    try:
        fh = open(p, "rb")  # noqa: SIM115
    except OSError as exc:
        raise InputError(f"{p}: cannot open: {exc.strerror}") from None
    channels: dict[int, Channel] = {}
    rows: dict[str, list[tuple[float, dict[str, float]]]] = {}
    stopped = ""
    n_bad_json = 0
    with fh:
        try:
            for rec in _records(fh, p.stat().st_size):
                if isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    ch = channels.get(rec.channel_id)
                    if ch is None or ch.message_encoding != "json":
                        continue
                    if topics is not None and ch.topic not in topics:
                        continue
                    vals: dict[str, float] = {}
                    try:  # RecursionError: nesting deeper than Python's stack
                        obj = json.loads(rec.data)
                        if isinstance(obj, dict):
                            _flatten(obj, "", vals)
                    except (ValueError, RecursionError, OverflowError):
                        n_bad_json += 1
                        continue
                    if vals:
                        rows.setdefault(ch.topic, []).append((rec.log_time * 1e-9, vals))
        except Exception as exc:  # truncated or corrupt: keep the complete chunks
            stopped = (f"stopped at byte {fh.tell()} of {p.stat().st_size}: "
                       f"{type(exc).__name__}: {str(exc)[:80]}")
    if not rows:
        what = f"; {stopped}" if stopped else ""
        raise InputError(f"{p}: no JSON messages with numeric fields{what}")
    out: dict[str, Trace] = {}
    for topic, msgs in rows.items():
        names: dict[str, None] = {}
        for _, v in msgs:
            names.update(dict.fromkeys(v))
        time_field = "t_s" if "t_s" in names else None
        prefix = _RENAME.get(topic, "")
        t = np.array([v.get("t_s", math.nan) if time_field else lt for lt, v in msgs])
        chans = {prefix + n: np.array([v.get(n, math.nan) for _, v in msgs])
                 for n in names if n != time_field}
        warns = [stopped] if stopped else []
        if n_bad_json:
            warns.append(f"{n_bad_json} messages not valid JSON skipped")
        out[topic] = finish(str(p), t, chans, {"format": "mcap", "topic": topic,
                                               "time_field": time_field or "log_time"}, warns)
    return out
