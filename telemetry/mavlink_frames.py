"""Frame building: MAVLink encoders with a sequence number of their own per link, the
parsers for what arrives, signing state, and frames for a recorded trace.

pymavlink advances `seq` only in `MAVLink.send()`; the vehicle packs frames itself
(`msg.pack`) so that one message can go to several links and to the recorder, so the
counter is kept here: every destination has its own encoder, and each frame packed for
it takes the next sequence number (mod 256). Ground stations compute link loss from
the gaps, per (link, system, component).

The streams sent every sample skip pymavlink's message objects where the bytes allow
it: on unsigned MAVLink 2, `V2Frames` and `Sequencer.pack_fields_for` pack a frame per
destination from the payload's packed fields (the run loop's fast path); elsewhere
`FastMessage` packs from the field values, and signed or MAVLink 1 frames go through
pymavlink itself. All three give pymavlink's bytes (tests/test_send_fast_path.py).
"""

from __future__ import annotations

import inspect
import math
import struct
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v10 import common as mavlink1
from pymavlink.dialects.v20 import common as mavlink2

from telemetry.mavlink_streams import HIGHRES_FIELDS

if TYPE_CHECKING:
    import numpy as np

mav = mavlink2  # constants are the same in both dialects
SIGNING_EPOCH_UNIX_S = 1420070400  # 2015-01-01 UTC
MAX_PARSERS = 32  # peers whose partial frames are kept (see PeerParsers)
V2_SIGNED = 0x01  # incompat flag: a 13-byte signature follows the CRC


def signing_timestamp(clock: Callable[[], float] = time.time) -> int:
    """MAVLink signing timestamp: 10 us units since 2015-01-01 UTC, from `clock()`
    (Unix seconds; injectable so a seeded test does not depend on the wall clock)."""
    return int((clock() - SIGNING_EPOCH_UNIX_S) * 1e5)


def make_encoder(version: int, sysid: int, compid: int, *, signing_key: bytes | None = None,
                 link_id: int = 0, clock: Callable[[], float] = time.time):
    """A pymavlink encoder (MAVLink 1 or 2) for one destination, signing if a key is given."""
    dialect = mavlink2 if version == 2 else mavlink1
    enc = dialect.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if signing_key is not None:
        if version != 2:
            raise ValueError("signing needs MAVLink 2")
        enc.signing.secret_key = signing_key
        enc.signing.link_id = link_id
        enc.signing.timestamp = signing_timestamp(clock)
        enc.signing.sign_outgoing = True
    return enc


def pack(msg, enc) -> bytes:
    """`msg` as a frame from `enc`, taking enc's next sequence number."""
    frame = bytes(msg.pack(enc))
    enc.seq = (enc.seq + 1) % 256
    return frame


class Sequencer:
    """One encoder per destination (`n` links, then the recorder): per-destination
    sequence numbers and signing timestamps. `pack_for(msg, dests)` returns the frame
    for each destination; unsigned destinations at the same sequence number share one
    packing (their bytes are identical)."""

    def __init__(self, n: int, version: int, sysid: int, compid: int, *,
                 signing_key: bytes | None = None, link_id: int = 0,
                 clock: Callable[[], float] = time.time) -> None:
        self.encoders = [make_encoder(version, sysid, compid, signing_key=signing_key,
                                      link_id=link_id, clock=clock) for _ in range(n)]
        self.signed = signing_key is not None
        self.clock = clock
        # Unsigned MAVLink 2: frames may be packed from payload fields (pack_fields_for).
        self.fast = version == 2 and not self.signed

    def pack_for(self, msg, dests: Iterable[int]) -> list[tuple[int, bytes]]:
        out: list[tuple[int, bytes]] = []
        by_seq: dict[int, bytes] = {}
        # Signing timestamps follow the clock (the spec's rule), not only +1 per frame:
        # a station connecting an hour into a run must not find them an hour behind.
        now = signing_timestamp(self.clock) if self.signed else 0
        for i in dests:
            enc = self.encoders[i]
            if self.signed and enc.signing.timestamp < now:
                enc.signing.timestamp = now
            frame = None if self.signed else by_seq.get(enc.seq)
            if frame is None:
                seq = enc.seq
                frame = pack(msg, enc)
                by_seq[seq] = frame
            else:
                enc.seq = (enc.seq + 1) % 256
            out.append((i, frame))
        return out

    def pack_fields_for(self, fmt: V2Frames, fields: bytes, count: int) -> list[bytes]:
        """pack_for's fast path for unsigned MAVLink 2 (`fast`): the frames of one message,
        from its packed `fields`, for destinations 0..count-1 in order, each taking its
        next sequence number (one packing for consecutive ones at the same number)."""
        out: list[bytes] = []
        last, frame = -1, b""
        encoders = self.encoders
        for i in range(count):
            enc = encoders[i]
            seq = enc.seq
            if seq != last:
                frame = v2_frame(fields, seq, fmt.sender_and_id, fmt.crc_extra)
                last = seq
            enc.seq = (seq + 1) % 256
            out.append(frame)
        return out


class FastMessage:
    """A MAVLink 2 message of a high-rate stream, packed straight from its field values.

    pymavlink builds a message object per message and packs it field by field; for the
    streams sent every sample that is most of the send path's cost. This packs the same
    bytes (the dialect's payload struct in wire order, trailing zeros stripped, the
    MAVLink 2 header, CRC-16/MCRF4XX with the message's CRC extra) with one struct call
    and one CRC call. Signed or MAVLink 1 encoders, and any attribute access (a test
    reading a field), go through the real pymavlink message, built on demand.
    """

    __slots__ = ("_args", "_cls", "_order")

    def __init__(self, cls, order: tuple[int, ...], args: tuple) -> None:
        self._cls = cls
        self._order = order
        self._args = args

    def get_type(self) -> str:
        return self._cls.msgname

    def message(self):
        """The pymavlink message with these fields."""
        return self._cls(*self._args)

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        if force_mavlink1 or mav.signing.sign_outgoing or not isinstance(mav, mavlink2.MAVLink):
            return self.message().pack(mav, force_mavlink1)
        cls, args = self._cls, self._args
        return v2_frame(cls.unpacker.pack(*[args[i] for i in self._order]), mav.seq,
                        _sender_and_id(mav.srcSystem, mav.srcComponent, cls.id),
                        _CRC_EXTRA[cls.crc_extra])

    def __getattr__(self, name: str):
        return getattr(self.message(), name)


_CRC = struct.Struct("<H")
_CRC_EXTRA = [bytes([i]) for i in range(256)]
try:
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx  # pymavlink's own fast CRC: (data, crc)
except ImportError:  # pragma: no cover - fastcrc comes with pymavlink
    def _mcrf4xx(data: bytes, initial: int | None = None) -> int:  # type: ignore[misc]
        acc = mavlink2.x25crc()
        acc.crc = 0xFFFF if initial is None else initial
        acc.accumulate(data)
        return acc.crc


def _sender_and_id(sysid: int, compid: int, msgid: int) -> bytes:
    """Header bytes 5-9 of a MAVLink 2 frame: system, component, message id (24 bits)."""
    return bytes((sysid, compid, msgid & 0xFF, (msgid >> 8) & 0xFF, msgid >> 16))


def v2_frame(fields: bytes, seq: int, sender_and_id: bytes, crc_extra: bytes) -> bytes:
    """An unsigned MAVLink 2 frame, as pymavlink's `MAVLink_message.pack` builds it: the
    payload `fields` (the dialect's struct, wire order) with its trailing zeros cut (one
    kept), the header (no incompat or compat flags, sequence number `seq`, then
    `sender_and_id`: `_sender_and_id`), CRC-16/MCRF4XX over all but the magic byte,
    then the message's `crc_extra` byte."""
    payload = fields.rstrip(b"\0") or b"\0"
    head = bytes((len(payload), 0, 0, seq)) + sender_and_id + payload
    return b"\xfd" + head + _CRC.pack(_mcrf4xx(crc_extra, _mcrf4xx(head, 0xFFFF)))


class V2Frames:
    """What the frames of one message type from one sender need beyond the payload: the
    payload struct `fields` (the dialect's, wire order), the header's sender and message
    id, the CRC extra byte. `Sequencer.pack_fields_for(fmt, fmt.fields.pack(...), n)`
    gives pymavlink's bytes (v2_frame) without a message object: the run loop's fast path
    for the streams sent every sample. Messages whose wire order is not the constructor's
    order (pymavlink sorts fields by size) or with array fields are refused (ValueError):
    their values would need reordering or flattening first."""

    __slots__ = ("crc_extra", "fields", "name", "sender_and_id")

    def __init__(self, name: str, sysid: int, compid: int) -> None:
        cls = mavlink2.mavlink_map[getattr(mavlink2, f"MAVLINK_MSG_ID_{name}")]
        if any(cls.array_lengths) or list(cls.fieldnames) != list(cls.ordered_fieldnames):
            raise ValueError(f"{name}: fields not in wire order or arrays: use FastMessage")
        self.name = cls.msgname
        self.fields = cls.unpacker  # struct.Struct, fields in wire order
        self.sender_and_id = _sender_and_id(sysid, compid, cls.id)
        self.crc_extra = _CRC_EXTRA[cls.crc_extra]


def fast_message_type(name: str):
    """A constructor `(*fields in the encode function's order) -> FastMessage` for the
    MAVLink 2 message `name` (fields without arrays only)."""
    cls = mavlink2.mavlink_map[getattr(mavlink2, f"MAVLINK_MSG_ID_{name}")]
    if any(cls.array_lengths):
        raise ValueError(f"{name} has array fields: not packed by FastMessage")
    order = tuple(cls.fieldnames.index(n) for n in cls.ordered_fieldnames)
    # Extension fields left out take their defaults (as pymavlink's constructor does).
    params = list(inspect.signature(cls.__init__).parameters.values())[1:]
    defaults = tuple(p.default for p in params)
    n = len(params)

    def make(*args) -> FastMessage:
        if len(args) < n:
            args = args + defaults[len(args):]
        return FastMessage(cls, order, args)

    return make


def frame_header(frame: bytes) -> tuple[int, int, int, int] | None:
    """(seq, sysid, compid, msgid) of a MAVLink 1 or 2 frame, None if too short."""
    if len(frame) >= 10 and frame[0] == 0xFD:
        return frame[4], frame[5], frame[6], frame[7] | (frame[8] << 8) | (frame[9] << 16)
    if len(frame) >= 6 and frame[0] == 0xFE:
        return frame[2], frame[3], frame[4], frame[5]
    return None


def resequence(frame: bytes, seq: int) -> bytes | None:
    """`frame` with sequence number `seq` and its CRC recomputed; None when that cannot be
    done (unknown message id: no CRC extra; or not a whole frame). A signed MAVLink 2
    frame loses its signature (it covers the sequence number and no key is at hand)."""
    hdr = frame_header(frame)
    if hdr is None:
        return None
    msgid = hdr[3]
    msgtype = mavlink2.mavlink_map.get(msgid)
    if msgtype is None:
        return None
    buf = bytearray(frame)
    if buf[0] == 0xFD:
        end = 10 + buf[1]
        if len(buf) < end + 2:
            return None
        buf[2] &= ~V2_SIGNED & 0xFF
        buf[4] = seq
        del buf[end + 2:]
    else:
        end = 6 + buf[1]
        if len(buf) < end + 2:
            return None
        buf[2] = seq
        del buf[end + 2:]
    crc = mavlink2.x25crc(bytes(buf[1:end]))
    crc.accumulate(struct.pack("B", msgtype.crc_extra))
    buf[end:end + 2] = struct.pack("<H", crc.crc)
    return bytes(buf)


class BoundedStamps(dict):
    """Signing stream timestamps, at most MAX_SIGNING_STREAMS per parser: a peer naming
    ever new streams in forged frames cannot grow them; the oldest stream is forgotten
    (its next frame must then be within a minute of the newest good timestamp)."""

    MAX_SIGNING_STREAMS = 64

    def __setitem__(self, key, value) -> None:
        if key not in self and len(self) >= self.MAX_SIGNING_STREAMS:
            del self[next(iter(self))]
        super().__setitem__(key, value)


def make_parser(signing_key: bytes | None, clock: Callable[[], float] = time.time):
    """A robust MAVLink 1 and 2 parser for one peer, checking signatures if keyed."""
    p = mavlink2.MAVLink(None)  # parses MAVLink 1 and 2 alike
    p.robust_parsing = True
    if signing_key is not None:
        p.signing.secret_key = signing_key
        # pymavlink takes a new stream's first timestamp if it is at most a minute
        # behind this one: left at 0, a signed frame captured any time ago replays.
        p.signing.timestamp = signing_timestamp(clock)
        # It also stores a timestamp per (link id, system, component) that any
        # signed frame with a good CRC names, before checking the signature.
        p.signing.stream_timestamps = BoundedStamps()
        # Accept unsigned frames at parse level: reads are allowed unsigned,
        # writes are checked by the vehicle with get_signed().
        p.signing.allow_unsigned_callback = lambda _mav, _msgid: True
    return p


class PeerParsers:
    """The parsers of what arrives: one per (link, peer) key, so partial frames from one
    peer cannot corrupt another's; at most `limit` (a flood from many source ports evicts
    the least recently heard peer's parser, memory stays bounded)."""

    def __init__(self, signing_key: bytes | None, clock: Callable[[], float] = time.time,
                 limit: int = MAX_PARSERS) -> None:
        self.signing_key = signing_key
        self.clock = clock
        self.limit = limit
        self._parsers: OrderedDict[tuple[int, object], Any] = OrderedDict()

    def __len__(self) -> int:
        return len(self._parsers)

    def parser(self, key: tuple[int, object]):
        """The parser of peer `key` (made on its first frame)."""
        p = self._parsers.get(key)
        if p is None:
            p = make_parser(self.signing_key, self.clock)
            self._parsers[key] = p
            if len(self._parsers) > self.limit:
                self._parsers.popitem(last=False)
        else:
            self._parsers.move_to_end(key)
        return p

    def parse(self, key: tuple[int, object], data: bytes, *, datagram: bool) -> list | None:
        """The messages (BAD_DATA included) that `data` from peer `key` completes; None when
        the parser raised on it. A datagram is parsed on its own: a frame never spans
        datagrams, so what a junk or truncated one left half-parsed is dropped first."""
        parser = self.parser(key)
        if datagram:
            # pymavlink's own reset of its input state, as in MAVLink.__init__.
            parser.buf = bytearray()
            parser.buf_index = 0
            parser.expected_length = mavlink2.HEADER_LEN_V1 + 2
            parser.have_prefix_error = False
        try:
            return parser.parse_buffer(data) or []
        except Exception:  # robust parsing still raises on some corrupt input
            return None


def imu_trace_frames(t_s: Sequence[float] | np.ndarray,
                     gyro_rad_s: Sequence[Sequence[float]] | np.ndarray,
                     accel_m_s2: Sequence[Sequence[float]] | np.ndarray | None = None, *,
                     sysid: int = 1, compid: int = 1) -> list[tuple[float, bytes]]:
    """MAVLink 2 frames that put a recorded gyro trace on the wire as this vehicle would:
    one HIGHRES_IMU per sample (body rates rad/s, accelerations m/s^2 where recorded) and
    a HEARTBEAT (rocket, ACTIVE) every second, as (time s, frame bytes) in time order,
    with consecutive sequence numbers.
    A sample whose gyro is NaN (a dropout in the recording) is not sent; a NaN
    acceleration is sent as 0 with its fields_updated bits cleared (marked not valid)."""
    enc = make_encoder(2, sysid, compid)
    out: list[tuple[float, bytes]] = []
    t0 = float(t_s[0]) if len(t_s) else 0.0
    next_beat = t0
    for i, t in enumerate(t_s):
        t = float(t)
        if t >= next_beat:
            beat = enc.heartbeat_encode(mav.MAV_TYPE_ROCKET, mav.MAV_AUTOPILOT_GENERIC, 0, 0,
                                        mav.MAV_STATE_ACTIVE)
            out.append((t, pack(beat, enc)))
            next_beat += 1.0
        g = [float(v) for v in gyro_rad_s[i]]
        if any(math.isnan(v) for v in g):
            continue
        a = [float(v) for v in accel_m_s2[i]] if accel_m_s2 is not None else [math.nan] * 3
        fields = HIGHRES_FIELDS
        if any(math.isnan(v) for v in a):
            a, fields = [0.0, 0.0, 0.0], HIGHRES_FIELDS & ~0x7  # bits 0-2: x/y/z acc
        us = max(0, round((t - t0) * 1e6))
        msg = enc.highres_imu_encode(us, *a, *g, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, fields)
        out.append((t, pack(msg, enc)))
    return out
