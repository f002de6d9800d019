"""What the vehicle answers besides parameters: commands (COMMAND_LONG and COMMAND_INT)
and the requests a ground station makes on connect (`RequestAnswers`, a part of
`telemetry.mavlink_vehicle.MavlinkVehicle`), and the messages only those answers carry.

- MAV_CMD_SET/GET_MESSAGE_INTERVAL and MAV_CMD_REQUEST_MESSAGE for the streams, the
  heartbeat, AUTOPILOT_VERSION (148) and PROTOCOL_VERSION (300);
  MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES and MAV_CMD_REQUEST_PROTOCOL_VERSION; any other
  command: COMMAND_ACK UNSUPPORTED, never silence.
- REQUEST_DATA_STREAM (signed if keyed): the rates of the streams of a MAV_DATA_STREAM group.
- MISSION_REQUEST_LIST (any mission type): MISSION_COUNT 0, there is no mission;
  MISSION_CLEAR_ALL: accepted; MISSION_COUNT (an upload): unsupported.
- TIMESYNC with tc1 == 0: answered with tc1 = our time since boot (ns), ts1 echoed.
- FILE_TRANSFER_PROTOCOL: `telemetry.mavlink_ftp` (the parameter file only).
"""

from __future__ import annotations

import hashlib
import re
import struct
from collections.abc import Callable, Iterable
from importlib import metadata as importlib_metadata
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mav

from telemetry.mavlink_streams import (
    DATA_STREAM_GROUPS,
    NO_SAMPLE_STREAMS,
    STREAM_BY_ID,
    STREAM_BY_NAME,
)

if TYPE_CHECKING:
    from telemetry.mavlink_ftp import FtpServer
    from telemetry.mavlink_params import ParamTable
    from telemetry.mavlink_streams import StreamEncoder
    from telemetry.mavlink_vehicle import VehicleConfig

# AUTOPILOT_VERSION capabilities: what this vehicle really does. Parameters are all
# REAL32 and carried as the float itself, which is both encodings' meaning for REAL32;
# C_CAST is ArduPilot's (and MAVProxy's default) reading. COMMAND_INT is handled like
# COMMAND_LONG; MAVFTP serves @PARAM/param.pck (telemetry.mavlink_ftp). No missions.
CAPABILITIES_V1 = (mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
                   | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                   | mav.MAV_PROTOCOL_CAPABILITY_FTP)
CAPABILITIES_V2 = CAPABILITIES_V1 | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
UID_SALT = b"burnout sounding-rocket emulator"

# PROTOCOL_VERSION (300) is not in pymavlink's common dialect: packed here from the
# message definition (minimal.xml): version, min_version, max_version (uint16, version
# * 100), spec_version_hash, library_version_hash (uint8[8]); CRC extra 217.
PROTOCOL_VERSION_ID = 300
PROTOCOL_VERSION_CRC_EXTRA = 217



def package_version() -> str:
    try:
        return importlib_metadata.version("burnout")
    except importlib_metadata.PackageNotFoundError:
        return "0.0.0"


def flight_sw_version(version: str) -> int:
    """AUTOPILOT_VERSION.flight_sw_version: major, minor, patch, FIRMWARE_VERSION_TYPE
    in bytes 3..0; a release ("1.2.3") is OFFICIAL, a pre-release marks its type."""
    m = re.match(r"^(\d+)(?:\.(\d+))?(?:\.(\d+))?(.*)$", version)
    if not m:
        return mav.FIRMWARE_VERSION_TYPE_DEV
    major, minor, patch = (min(int(g or 0), 255) for g in m.groups()[:3])
    rest = m.group(4).lower()
    kind = (mav.FIRMWARE_VERSION_TYPE_DEV if "dev" in rest or "+" in rest
            else mav.FIRMWARE_VERSION_TYPE_RC if "rc" in rest
            else mav.FIRMWARE_VERSION_TYPE_BETA if "b" in rest
            else mav.FIRMWARE_VERSION_TYPE_ALPHA if "a" in rest
            else mav.FIRMWARE_VERSION_TYPE_OFFICIAL)
    return (major << 24) | (minor << 16) | (patch << 8) | kind


def vehicle_uid(sysid: int) -> int:
    """A stable 64-bit uid: the same vehicle (system id) has the same uid on every run,
    so a ground station that keys its cache on it finds it again; never 0."""
    digest = hashlib.sha256(UID_SALT + bytes([sysid & 0xFF])).digest()
    return int.from_bytes(digest[:8], "little") or 1


def autopilot_version(enc, sysid: int, mavlink_version: int):
    """The AUTOPILOT_VERSION message of this vehicle."""
    caps = CAPABILITIES_V2 if mavlink_version == 2 else CAPABILITIES_V1
    custom = list(hashlib.sha256(package_version().encode()).digest()[:8])
    return enc.autopilot_version_encode(caps, flight_sw_version(package_version()), 0, 0, 0,
                                        custom, [0] * 8, [0] * 8, 0, 0, vehicle_uid(sysid))


class ProtocolVersionMessage(mav.MAVLink_message):
    """PROTOCOL_VERSION (300), packed with the encoder's sequence number and signing."""

    id = PROTOCOL_VERSION_ID
    msgname = "PROTOCOL_VERSION"
    crc_extra = PROTOCOL_VERSION_CRC_EXTRA

    def __init__(self, version: int = 200, min_version: int = 100,
                 max_version: int = 200) -> None:
        super().__init__(PROTOCOL_VERSION_ID, "PROTOCOL_VERSION")
        self._fieldnames = ["version", "min_version", "max_version", "spec_version_hash",
                            "library_version_hash"]
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash = bytes(8)  # unknown: the dialect carries no hash
        self.library_version_hash = hashlib.sha256(
            f"pymavlink {_pymavlink_version()}".encode()).digest()[:8]

    def pack(self, mav_, force_mavlink1: bool = False) -> bytes:
        payload = struct.pack("<HHH8s8s", self.version, self.min_version, self.max_version,
                              self.spec_version_hash, self.library_version_hash)
        return self._pack(mav_, PROTOCOL_VERSION_CRC_EXTRA, payload, force_mavlink1)


def _pymavlink_version() -> str:
    try:
        return importlib_metadata.version("pymavlink")
    except importlib_metadata.PackageNotFoundError:
        return "unknown"


class RequestAnswers:
    """The vehicle's answers to commands and requests, each to the asking link (`_reply`).

    A part of MavlinkVehicle (mixed into it, which routes the messages here): the answers
    act on the vehicle's stream rates, home and heartbeat, declared below for the types.
    A write (a rate change) needs a signature when the vehicle has a signing key; reads do
    not. Every command is answered by a COMMAND_ACK.
    """

    if TYPE_CHECKING:
        config: VehicleConfig
        enc: Any
        table: ParamTable
        streams: StreamEncoder
        ftp: FtpServer
        refused: int
        t_s: float
        log: Callable[[str], None]
        _reply_to: tuple[int, ...]
        _sample: object | None

        @property
        def rates(self) -> dict[str, float]: ...
        @property
        def defaults(self) -> dict[str, float]: ...
        def set_rate(self, name: str, hz: float) -> None: ...
        def heartbeat(self, to: Iterable[int] | None = None) -> None: ...
        def send_home(self, to: Iterable[int] | None = None) -> None: ...
        def _send_stream(self, name: str, to: Iterable[int] | None = None) -> bool: ...
        def _reply(self, msg) -> None: ...

    def _authorised(self, m) -> bool:
        return self.config.signing_key is None or m.get_signed()

    def _answer_request(self, t: str, m, link_index: int) -> None:
        """Answer message `m` of type `t` (not a PARAM_* one) from link `link_index`."""
        if t in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(m)
        elif t == "REQUEST_DATA_STREAM":
            if not self._authorised(m):
                self.refused += 1
                return
            names = DATA_STREAM_GROUPS.get(m.req_stream_id, ())
            for n in names:
                if STREAM_BY_NAME[n].hil_only and not self.config.hil:
                    continue
                if STREAM_BY_NAME[n].flight_only and not self.config.flight:
                    continue
                self.set_rate(n, float(m.req_message_rate) if m.start_stop else 0.0)
        elif t == "MISSION_REQUEST_LIST":
            self._reply(self.enc.mission_count_encode(
                m.get_srcSystem(), m.get_srcComponent(), 0, getattr(m, "mission_type", 0)))
        elif t == "MISSION_CLEAR_ALL":
            self._reply(self.enc.mission_ack_encode(
                m.get_srcSystem(), m.get_srcComponent(), mav.MAV_MISSION_ACCEPTED,
                getattr(m, "mission_type", 0)))
        elif t == "MISSION_COUNT":  # an upload: this vehicle flies no mission
            self._reply(self.enc.mission_ack_encode(
                m.get_srcSystem(), m.get_srcComponent(), mav.MAV_MISSION_UNSUPPORTED,
                getattr(m, "mission_type", 0)))
        elif t == "TIMESYNC":
            if m.tc1 == 0:  # a request; tc1 != 0 is an answer to someone's request
                # Our clock: time since boot (simulated, as in every timestamp we send),
                # at least 1 ns so that the answer is never taken for a request.
                self._reply(self.enc.timesync_encode(max(1, round(self.t_s * 1e9)), m.ts1))
        elif t == "FILE_TRANSFER_PROTOCOL":
            peer = (link_index, m.get_srcSystem(), m.get_srcComponent())
            for payload in self.ftp.handle(peer, m.payload):
                self._reply(self.enc.file_transfer_protocol_encode(
                    0, m.get_srcSystem(), m.get_srcComponent(), payload))

    def _ack(self, m, result: int) -> None:
        self._reply(self.enc.command_ack_encode(m.command, result, 0, 0, m.get_srcSystem(),
                                                m.get_srcComponent()))

    def _command(self, m) -> None:
        cmd = m.command
        if not self._authorised(m):
            self.refused += 1
            self.log(f"refused unsigned {m.get_type()} {cmd}")
            self._ack(m, mav.MAV_RESULT_DENIED)
            return
        if cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            spec = STREAM_BY_ID.get(int(m.param1))
            if spec is None:
                self._ack(m, mav.MAV_RESULT_DENIED)
                return
            us = m.param2
            if us == 0:
                hz = self.defaults[spec.name]
            elif us < 0:
                hz = 0.0
            else:
                # Within the SR_* parameter's range: an interval of 1e-45 us would give a
                # rate that no REAL32 PARAM_VALUE can carry (OverflowError when listed).
                hz = min(1e6 / us, self.table.maximum_of_stream(spec))
            self.set_rate(spec.name, hz)
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
        elif cmd == mav.MAV_CMD_GET_MESSAGE_INTERVAL:
            spec = STREAM_BY_ID.get(int(m.param1))
            if spec is None:
                self._ack(m, mav.MAV_RESULT_DENIED)
                return
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
            hz = self.rates[spec.name]
            self._reply(self.enc.message_interval_encode(spec.msgid,
                                                         int(1e6 / hz) if hz else -1))
        elif cmd == mav.MAV_CMD_REQUEST_MESSAGE:
            self._request_message(m, int(m.param1))
        elif cmd == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._request_message(m, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        elif cmd == mav.MAV_CMD_REQUEST_PROTOCOL_VERSION:
            self._request_message(m, PROTOCOL_VERSION_ID)
        elif cmd == mav.MAV_CMD_GET_HOME_POSITION:  # deprecated, still sent by older tools
            self._request_message(m, mav.MAVLINK_MSG_ID_HOME_POSITION)
        else:
            self._ack(m, mav.MAV_RESULT_UNSUPPORTED)

    def _request_message(self, m, msgid: int) -> None:
        """MAV_CMD_REQUEST_MESSAGE: ACK, then the message, to the asking link."""
        if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
            self.heartbeat(self._reply_to)
        elif msgid == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
            self._reply(autopilot_version(self.enc, self.config.sysid,
                                          self.config.mavlink_version))
        elif msgid == PROTOCOL_VERSION_ID:
            if self.config.mavlink_version != 2:
                # MAVLink 1 cannot carry message 300: the ground station stays on v1.
                self._ack(m, mav.MAV_RESULT_UNSUPPORTED)
                return
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
            self._reply(ProtocolVersionMessage())
        elif msgid == mav.MAVLINK_MSG_ID_HOME_POSITION and self.streams.home is not None:
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
            self.send_home(self._reply_to)
        elif msgid in STREAM_BY_ID and STREAM_BY_ID[msgid].flight_only and (
                self.streams.flight is None):
            self._ack(m, mav.MAV_RESULT_DENIED)  # no whole flight (yet): nothing to send
        elif msgid in STREAM_BY_ID and (self._sample is not None
                                        or STREAM_BY_ID[msgid].name in NO_SAMPLE_STREAMS):
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
            self._send_stream(STREAM_BY_ID[msgid].name, self._reply_to)
        else:
            self._ack(m, mav.MAV_RESULT_DENIED)
