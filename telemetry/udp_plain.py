"""Plain UDP telemetry for tools that do not speak MAVLink: format, sender and decoder.

Specification: docs/udp-format.md. One datagram per simulated sample, either a
little-endian binary struct (default) or one JSON object (JSON-lines: one object per
datagram, terminated by a newline). Version 1, binary layout:

    offset size type     field
    0      4    char[4]  magic b"BRNT"
    4      2    uint16   version (1)
    6      2    uint16   flags (bit 0: readings are ideal sensors; bits 1, 2, 3: gyro,
                             accel, yaw gyro dropped out on this sample, value NaN)
    8      4    uint32   seq, +1 per datagram from 0, wraps at 2^32
    12     8    float64  t_s, simulated time since boot (s)
    20     12   float32  gyro x, y, z (rad/s, body frame)
    32     4    float32  yaw_gyro, the yaw-gyro trace (rad)
    36     12   float32  accel x, y, z (m/s^2, body frame, gravity excluded)
    48     12   float32  roll, pitch, yaw (rad, relative to the burnout flight path)
    60              (total size)

Version 2 (a whole flight, `burnout run flight`): the version-1 layout with version 2,
then the flight block (`UdpFlight`, 80 bytes, 140 in all; docs/udp-format.md). Runs
without a trajectory (the paper scenarios) still send version 1, byte for byte.
"""

from __future__ import annotations

import json
import math
import socket
import struct
from dataclasses import dataclass

from telemetry.links import local_address_for
from telemetry.run_config import RunConfigError

MAGIC = b"BRNT"
VERSION = 1
VERSION_FLIGHT = 2
FLAG_IDEAL = 1
FLAG_GYRO_DROPOUT = 2  # a sensor fault (sim.sensor_faults): some gyro axis has no reading
FLAG_ACCEL_DROPOUT = 4
FLAG_YAW_GYRO_DROPOUT = 8
_STRUCT = struct.Struct("<4sHHId3ff3f3f")
SIZE = _STRUCT.size  # 60 bytes
# phase, gps fix type, flight flags; lat, lon (deg); alt MSL (m); velocity N, E, D (m/s);
# airspeed (m/s), Mach, dynamic pressure (Pa); baro pressure (Pa), temperature (degC),
# altitude (m); GPS lat, lon (deg), alt MSL (m)
_FLIGHT = struct.Struct("<BBHddf3f6fddf")
SIZE_FLIGHT = SIZE + _FLIGHT.size  # 140 bytes
FLIGHT_BARO_UPDATED = 1  # flight flags: a new barometer conversion at this sample
FLIGHT_BARO_SATURATED = 2
FLIGHT_GPS_NEW = 4  # a new GPS fix (epoch) at this sample


@dataclass(frozen=True)
class UdpFlight:
    """The flight block of a version-2 datagram: the trajectory's truth (position,
    velocity NED, air data), the barometer reading and the latest GPS fix (fix_type 0:
    no fix, its position 0). Units as in the names."""

    phase: int
    gps_fix_type: int
    flags: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned_m_s: tuple[float, float, float]
    airspeed_m_s: float
    mach: float
    dynamic_pressure_pa: float
    baro_pressure_pa: float
    baro_temperature_c: float
    baro_altitude_m: float
    gps_lat_deg: float
    gps_lon_deg: float
    gps_alt_msl_m: float

    @classmethod
    def of(cls, fs) -> UdpFlight:
        """From a `telemetry.flight_feed.FlightSample`."""
        s, b, g = fs.state, fs.baro, fs.gps
        ok = g is not None and g.valid
        flags = ((FLIGHT_BARO_UPDATED if b.updated else 0)
                 | (FLIGHT_BARO_SATURATED if b.saturated else 0)
                 | (FLIGHT_GPS_NEW if fs.gps_new else 0))
        return cls(int(s.phase), g.fix_type if ok else 0, flags, s.lat_deg, s.lon_deg,
                   s.alt_msl_m, (s.vel_north_m_s, s.vel_east_m_s, -s.vel_up_m_s),
                   s.airspeed_m_s, s.mach, s.dynamic_pressure_pa, b.pressure_pa,
                   b.temperature_c, b.altitude_m, g.lat_deg if ok else 0.0,
                   g.lon_deg if ok else 0.0, g.alt_msl_m if ok else 0.0)

    def values(self) -> tuple:
        return (self.phase, self.gps_fix_type, self.flags,
                *(finite(v) for v in (self.lat_deg, self.lon_deg, self.alt_msl_m,
                                      *self.vel_ned_m_s, self.airspeed_m_s, self.mach,
                                      self.dynamic_pressure_pa, self.baro_pressure_pa,
                                      self.baro_temperature_c, self.baro_altitude_m,
                                      self.gps_lat_deg, self.gps_lon_deg,
                                      self.gps_alt_msl_m)))

    @classmethod
    def from_values(cls, v) -> UdpFlight:
        return cls(int(v[0]), int(v[1]), int(v[2]), float(v[3]), float(v[4]), float(v[5]),
                   (float(v[6]), float(v[7]), float(v[8])), *(float(x) for x in v[9:]))


@dataclass(frozen=True)
class UdpSample:
    """One decoded datagram. Units as in the field names; angles in rad."""

    seq: int
    t_s: float
    gyro_rad_s: tuple[float, float, float]
    yaw_gyro_rad: float
    accel_m_s2: tuple[float, float, float]
    attitude_rad: tuple[float, float, float]
    flags: int = 0
    version: int = VERSION
    flight: UdpFlight | None = None  # version 2 only


def encode_binary(s: UdpSample) -> bytes:
    """The 60-byte version-1 datagram, or with a flight block the 140-byte version 2."""
    head = _STRUCT.pack(
        MAGIC, VERSION if s.flight is None else VERSION_FLIGHT, s.flags, s.seq & 0xFFFFFFFF,
        s.t_s, *s.gyro_rad_s, s.yaw_gyro_rad, *s.accel_m_s2, *s.attitude_rad,
    )
    return head if s.flight is None else head + _FLIGHT.pack(*s.flight.values())


def encode_json(s: UdpSample) -> bytes:
    """One JSON object and a newline (UTF-8)."""
    obj: dict[str, object] = {
        "format": "burnout-udp",
        "version": VERSION if s.flight is None else VERSION_FLIGHT,
        "flags": s.flags,
        "seq": s.seq & 0xFFFFFFFF,
        "t_s": s.t_s,
        "gyro_rad_s": list(s.gyro_rad_s),
        "yaw_gyro_rad": s.yaw_gyro_rad,
        "accel_m_s2": list(s.accel_m_s2),
        "attitude_rad": list(s.attitude_rad),
    }
    if s.flight is not None:
        f = s.flight
        obj["flight"] = {
            "phase": f.phase, "gps_fix_type": f.gps_fix_type, "flags": f.flags,
            "lat_deg": f.lat_deg, "lon_deg": f.lon_deg, "alt_msl_m": finite(f.alt_msl_m),
            "vel_ned_m_s": [finite(v) for v in f.vel_ned_m_s],
            "airspeed_m_s": finite(f.airspeed_m_s), "mach": finite(f.mach),
            "dynamic_pressure_pa": finite(f.dynamic_pressure_pa),
            "baro_pressure_pa": finite(f.baro_pressure_pa),
            "baro_temperature_c": finite(f.baro_temperature_c),
            "baro_altitude_m": finite(f.baro_altitude_m), "gps_lat_deg": f.gps_lat_deg,
            "gps_lon_deg": f.gps_lon_deg, "gps_alt_msl_m": finite(f.gps_alt_msl_m)}
    return (json.dumps(obj, separators=(",", ":")) + "\n").encode()


def decode(datagram: bytes) -> UdpSample:
    """Either encoding -> UdpSample. Raises ValueError on anything else."""
    if datagram[:4] == MAGIC:
        if len(datagram) < SIZE:
            raise ValueError(f"short datagram: {len(datagram)} bytes, version 1 has {SIZE}")
        f = _STRUCT.unpack_from(datagram)
        if f[1] not in (VERSION, VERSION_FLIGHT):
            raise ValueError(f"unsupported version {f[1]} (this decoder reads 1 and 2)")
        flight = None
        if f[1] == VERSION_FLIGHT:
            if len(datagram) < SIZE_FLIGHT:
                raise ValueError(f"short datagram: {len(datagram)} bytes, version 2 has "
                                 f"{SIZE_FLIGHT}")
            flight = UdpFlight.from_values(_FLIGHT.unpack_from(datagram, SIZE))
        return UdpSample(f[3], f[4], f[5:8], f[8], f[9:12], f[12:15], f[2], f[1], flight)
    if datagram[:1] == b"{":
        try:
            o = json.loads(datagram)
            if o.get("format") != "burnout-udp" or o.get("version") not in (VERSION,
                                                                              VERSION_FLIGHT):
                raise ValueError("not a burnout-udp version 1 or 2 object")
            flight = None
            if o["version"] == VERSION_FLIGHT:
                fo = o["flight"]
                flight = UdpFlight.from_values((
                    fo["phase"], fo["gps_fix_type"], fo["flags"], fo["lat_deg"],
                    fo["lon_deg"], fo["alt_msl_m"], *fo["vel_ned_m_s"], fo["airspeed_m_s"],
                    fo["mach"], fo["dynamic_pressure_pa"], fo["baro_pressure_pa"],
                    fo["baro_temperature_c"], fo["baro_altitude_m"], fo["gps_lat_deg"],
                    fo["gps_lon_deg"], fo["gps_alt_msl_m"]))
            return UdpSample(
                int(o["seq"]), float(o["t_s"]), tuple(o["gyro_rad_s"]),
                float(o["yaw_gyro_rad"]), tuple(o["accel_m_s2"]), tuple(o["attitude_rad"]),
                int(o["flags"]), int(o["version"]), flight,
            )
        except (KeyError, TypeError, json.JSONDecodeError) as exc:
            raise ValueError(f"bad JSON datagram: {exc}") from None
    raise ValueError("not a burnout-udp datagram (bad magic)")


class SequenceTracker:
    """Counts lost and reordered datagrams from their sequence numbers (mod 2^32)."""

    def __init__(self) -> None:
        self.expected: int | None = None
        self.received = 0
        self.lost = 0
        self.out_of_order = 0

    def feed(self, seq: int) -> int:
        """Account for one datagram; returns how many were missing just before it."""
        self.received += 1
        if self.expected is None:
            self.expected = (seq + 1) & 0xFFFFFFFF
            return 0
        gap = (seq - self.expected) & 0xFFFFFFFF
        if gap >= 0x80000000:  # behind the expected number: late or duplicate
            self.out_of_order += 1
            self.lost = max(0, self.lost - 1)
            return 0
        self.lost += gap
        self.expected = (seq + 1) & 0xFFFFFFFF
        return gap


def parse_hostport(text: str) -> tuple[str, int]:
    """'HOST:PORT' (HOST defaults to 127.0.0.1) -> (host, port). ValueError otherwise."""
    host, sep, port = text.rpartition(":")
    try:
        p = int(port)
    except ValueError:
        p = -1
    if not sep or not 1 <= p <= 65535:
        raise ValueError(f"expected HOST:PORT with a port in 1..65535, got {text!r}")
    return host or "127.0.0.1", p


def finite(x: float) -> float:
    """NaN and infinities would be valid float32 but break JSON readers: send 0 instead."""
    return x if math.isfinite(x) else 0.0


class UdpSender:
    """The plain-UDP stream of a run: one datagram per sample to `target` (HOST:PORT) in
    `fmt` ("binary" or "json"), from a non-blocking socket bound to the matching local
    address; datagrams the OS refuses are counted, never fatal. Bad values raise
    RunConfigError naming the RunConfig field (udp, udp_format)."""

    def __init__(self, target: str, fmt: str) -> None:
        try:
            self.addr = parse_hostport(target)
        except ValueError as exc:
            raise RunConfigError("udp", str(exc)) from None
        if fmt not in ("binary", "json"):
            raise RunConfigError("udp_format", f"expected binary or json, got {fmt!r}")
        self.encode = encode_binary if fmt == "binary" else encode_json
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        local = local_address_for(self.addr[0])
        self.sock.bind((local, 0))
        self.seq = 0
        self.sent = 0
        self.dropped = 0

    def send(self, s: UdpSample) -> None:
        try:
            self.sock.sendto(self.encode(s), self.addr)
            self.sent += 1
        except OSError:  # nobody listening (ICMP) or a full buffer: counted, not fatal
            self.dropped += 1
        self.seq += 1

    def close(self) -> None:
        self.sock.close()
