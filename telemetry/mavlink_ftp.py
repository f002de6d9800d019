"""A MAVFTP server that holds one file: `@PARAM/param.pck`, the parameter table packed
as ArduPilot does, so a ground station that fetches parameters over FTP first (MAVProxy)
gets them all in one burst instead of waiting for time-outs.

Protocol (https://mavlink.io/en/services/ftp.html): every request is answered at once,
with the request's session and sequence number + 1. OpenFileRO of `@PARAM/param.pck`
(any `?` options; defaults are not sent) snapshots the table and answers ACK with the
file size; ReadFile and BurstReadFile return the bytes (a burst in packets of at most
239 bytes, `burst_complete` on the last; past the end: NAK EndOfFile); TerminateSession
and ResetSessions close. Any other path: NAK FileNotFound; writes and anything else:
NAK UnknownCommand; a read on a session not open: NAK InvalidSession. At most
MAX_SESSIONS files are open at once (NAK NoSessionsAvailable beyond), so a flood of
opens cannot grow memory.

param.pck format (MAVProxy's `param_ftp.ftp_param_decode`): a header `<HHH` (magic
0x671b, number of parameters, total), then per parameter one byte of type (4 = float),
one byte ((name length - 1) << 4 | length of the prefix shared with the previous name),
the rest of the name, and the value (`<f`).
"""

from __future__ import annotations

import struct
from collections import OrderedDict
from collections.abc import Callable, Sequence

PARAM_FILE = "@PARAM/param.pck"
PARAM_MAGIC = 0x671B  # without defaults
PARAM_TYPE_FLOAT = 4
MAX_SESSIONS = 4
MAX_DATA = 239  # payload bytes after the 12-byte header
PAYLOAD_BYTES = 251
MAX_BURST_PACKETS = 64  # bounded work per request (a parameter file needs a handful)

OP_TERMINATE_SESSION, OP_RESET_SESSIONS, OP_LIST_DIRECTORY, OP_OPEN_FILE_RO = 1, 2, 3, 4
OP_READ_FILE, OP_BURST_READ_FILE = 5, 15
PATH_OPS = frozenset({OP_LIST_DIRECTORY, OP_OPEN_FILE_RO, 8, 10, 13, 14})
SESSION_OPS = frozenset({OP_TERMINATE_SESSION, OP_READ_FILE, 7, OP_BURST_READ_FILE})
ACK, NAK = 128, 129
ERR_INVALID_SESSION, ERR_NO_SESSIONS, ERR_EOF = 4, 5, 6
ERR_UNKNOWN_COMMAND, ERR_FILE_NOT_FOUND = 7, 10


def pack_param_file(params: Sequence[tuple[str, float]]) -> bytes:
    """The param.pck bytes of (name, value) pairs, in index order."""
    out = bytearray(struct.pack("<HHH", PARAM_MAGIC, len(params), len(params)))
    last = b""
    for name, value in params:
        raw = name.encode("ascii")[:16]
        common = 0
        while common < min(len(raw) - 1, len(last), 15) and raw[common] == last[common]:
            common += 1
        rest = raw[common:]
        out += bytes([PARAM_TYPE_FLOAT, ((len(rest) - 1) << 4) | common]) + rest
        out += struct.pack("<f", value)
        last = raw
    return bytes(out)


def _reply(seq: int, session: int, code: int, req_opcode: int, offset: int = 0,
           data: bytes = b"", burst_complete: int = 0) -> list[int]:
    hdr = struct.pack("<HBBBBBBI", (seq + 1) % 65536, session, code, len(data), req_opcode,
                      burst_complete, 0, offset)
    return list((hdr + data).ljust(PAYLOAD_BYTES, b"\0"))


def _nak(seq: int, session: int, req_opcode: int, error: int) -> list[int]:
    return _reply(seq, session, NAK, req_opcode, data=bytes([error]))


class FtpServer:
    """MAVFTP for one vehicle. `param_file()` returns the current param.pck bytes.

    Sessions are keyed by (peer, session id): two ground stations choosing the same id
    do not share a file.
    """

    def __init__(self, param_file: Callable[[], bytes]) -> None:
        self.param_file = param_file
        self.sessions: OrderedDict[tuple[object, int], bytes] = OrderedDict()

    def handle(self, peer: object, request: Sequence[int]) -> list[list[int]]:
        """The reply payloads (FILE_TRANSFER_PROTOCOL.payload) to one request payload."""
        req = bytes(request[:PAYLOAD_BYTES]).ljust(12, b"\0")
        seq, session, opcode, size, _req, _burst, _pad, offset = struct.unpack_from(
            "<HBBBBBBI", req)
        data = req[12:12 + size]
        key = (peer, session)
        if opcode == OP_RESET_SESSIONS:
            for stale in [k for k in self.sessions if k[0] == peer]:
                del self.sessions[stale]
            return [_reply(seq, session, ACK, opcode)]
        if opcode == OP_OPEN_FILE_RO:
            path = data.split(b"\0", 1)[0].decode("ascii", "replace")
            if path.split("?", 1)[0] != PARAM_FILE:
                return [_nak(seq, session, opcode, ERR_FILE_NOT_FOUND)]
            if key not in self.sessions and len(self.sessions) >= MAX_SESSIONS:
                return [_nak(seq, session, opcode, ERR_NO_SESSIONS)]
            snapshot = self.param_file()  # the values at the time of opening
            self.sessions[key] = snapshot
            return [_reply(seq, session, ACK, opcode, data=struct.pack("<I", len(snapshot)))]
        if opcode in SESSION_OPS:
            blob = self.sessions.get(key)
            if blob is None or opcode == 7:  # WriteFile: nothing is open for writing
                return [_nak(seq, session, opcode, ERR_INVALID_SESSION)]
            if opcode == OP_TERMINATE_SESSION:
                del self.sessions[key]
                return [_reply(seq, session, ACK, opcode)]
            if offset >= len(blob):
                return [_reply(seq, session, NAK, opcode, offset, bytes([ERR_EOF]))]
            chunk = max(1, min(size or MAX_DATA, MAX_DATA))
            if opcode == OP_READ_FILE:
                return [_reply(seq, session, ACK, opcode, offset, blob[offset:offset + chunk])]
            out = []
            for k in range(MAX_BURST_PACKETS):
                part = blob[offset:offset + chunk]
                last = offset + len(part) >= len(blob) or k == MAX_BURST_PACKETS - 1
                out.append(_reply(seq, session, ACK, opcode, offset, part, int(last)))
                offset += len(part)
                if last:
                    break
            return out
        if opcode in PATH_OPS:
            return [_nak(seq, session, opcode, ERR_FILE_NOT_FOUND)]
        return [_nak(seq, session, opcode, ERR_UNKNOWN_COMMAND)]
