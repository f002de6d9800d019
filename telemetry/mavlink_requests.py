"""What the vehicle answers besides parameters: commands (COMMAND_LONG and COMMAND_INT)
and the requests a ground station makes on connect.

- MAV_CMD_SET/GET_MESSAGE_INTERVAL and MAV_CMD_REQUEST_MESSAGE for the streams, the
  heartbeat, AUTOPILOT_VERSION (148) and PROTOCOL_VERSION (300);
  MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES and MAV_CMD_REQUEST_PROTOCOL_VERSION; any other
  command: COMMAND_ACK UNSUPPORTED, never silence.
- MISSION_REQUEST_LIST (any mission type): MISSION_COUNT 0, there is no mission.
- TIMESYNC with tc1 == 0: answered with tc1 = our time since boot (ns), ts1 echoed.
- FILE_TRANSFER_PROTOCOL: `telemetry.mavlink_ftp` (the parameter file only).
"""

from __future__ import annotations

import hashlib
import re
import struct
from importlib import metadata as importlib_metadata

from pymavlink.dialects.v20 import common as mav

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
