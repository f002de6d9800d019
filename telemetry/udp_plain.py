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
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass

MAGIC = b"BRNT"
VERSION = 1
FLAG_IDEAL = 1
FLAG_GYRO_DROPOUT = 2  # a sensor fault (sim.sensor_faults): some gyro axis has no reading
FLAG_ACCEL_DROPOUT = 4
FLAG_YAW_GYRO_DROPOUT = 8
_STRUCT = struct.Struct("<4sHHId3ff3f3f")
SIZE = _STRUCT.size  # 60 bytes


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


def encode_binary(s: UdpSample) -> bytes:
    """The 60-byte version-1 datagram."""
    return _STRUCT.pack(
        MAGIC, VERSION, s.flags, s.seq & 0xFFFFFFFF, s.t_s, *s.gyro_rad_s, s.yaw_gyro_rad,
        *s.accel_m_s2, *s.attitude_rad,
    )


def encode_json(s: UdpSample) -> bytes:
    """One JSON object and a newline (UTF-8)."""
    obj = {
        "format": "burnout-udp",
        "version": VERSION,
        "flags": s.flags,
        "seq": s.seq & 0xFFFFFFFF,
        "t_s": s.t_s,
        "gyro_rad_s": list(s.gyro_rad_s),
        "yaw_gyro_rad": s.yaw_gyro_rad,
        "accel_m_s2": list(s.accel_m_s2),
        "attitude_rad": list(s.attitude_rad),
    }
    return (json.dumps(obj, separators=(",", ":")) + "\n").encode()


def decode(datagram: bytes) -> UdpSample:
    """Either encoding -> UdpSample. Raises ValueError on anything else."""
    if datagram[:4] == MAGIC:
        if len(datagram) < SIZE:
            raise ValueError(f"short datagram: {len(datagram)} bytes, version 1 has {SIZE}")
        f = _STRUCT.unpack_from(datagram)
        if f[1] != VERSION:
            raise ValueError(f"unsupported version {f[1]}")
        return UdpSample(f[3], f[4], f[5:8], f[8], f[9:12], f[12:15], f[2], f[1])
    if datagram[:1] == b"{":
        try:
            o = json.loads(datagram)
            if o.get("format") != "burnout-udp" or o.get("version") != VERSION:
                raise ValueError("not a burnout-udp version 1 object")
            return UdpSample(
                int(o["seq"]), float(o["t_s"]), tuple(o["gyro_rad_s"]),
                float(o["yaw_gyro_rad"]), tuple(o["accel_m_s2"]), tuple(o["attitude_rad"]),
                int(o["flags"]), int(o["version"]),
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
