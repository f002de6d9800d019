"""Independent writers for the replay tests: files built by the formats' own
(pymavlink's encoder, mcap's Writer) or byte by byte from a published spec (ULog),
never by inverting our readers."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
# The real flight logs live beside the clone (../shared/flightlogs), never inside it;
# BURNOUT_FLIGHTLOGS points elsewhere for a checkout laid out differently.
FLIGHTLOGS = Path(os.environ.get("BURNOUT_FLIGHTLOGS") or ROOT.parent / "shared" / "flightlogs")
CATS_LOG = FLIGHTLOGS / "cats_hedy_imu.csv"
CATS_ABSENT = (f"real flight log absent: {CATS_LOG} (the shared flightlogs folder sits beside "
               "the clone in CI and is not part of the repository)")


def rerun_env(tmp: Path) -> dict[str, str]:
    """Environment with Rerun analytics off: rerun 0.41 reads its config from
    $XDG_CONFIG_HOME/rerun/analytics.json (`rerun analytics disable` writes it) and does
    not send from CI (the `CI` variable)."""
    env = dict(os.environ, XDG_CONFIG_HOME=str(tmp / "xdg"), CI="1")
    rerun = Path(sys.executable).parent / "rerun"
    if rerun.exists():
        subprocess.run([str(rerun), "analytics", "disable"], env=env, capture_output=True,
                       timeout=30, check=False)
    return env


def write_tlog(path: Path, t_s: np.ndarray, gyro: np.ndarray, kind: str = "HIGHRES_IMU",
               v1: bool = False) -> list[int]:
    """A .tlog through pymavlink's encoder; returns the byte offset of each record."""
    if v1:
        from pymavlink.dialects.v10 import common as dialect
    else:
        from pymavlink.dialects.v20 import common as dialect
    mav = dialect.MAVLink(None, srcSystem=1, srcComponent=1)
    offsets = []
    with open(path, "wb") as fh:
        hb = dialect.MAVLink_heartbeat_message(2, 0, 0, 0, 4, 3)  # ROCKET, GENERIC
        fh.write(struct.pack(">Q", 1_000_000) + hb.pack(mav))
        for t, g in zip(t_s, gyro, strict=True):
            if kind == "HIGHRES_IMU":
                msg = dialect.MAVLink_highres_imu_message(
                    round(t * 1e6), 0.0, 0.0, -9.8, *g, 0, 0, 0, 1013.0, 0, 0, 20.0, 0x3F)
            elif kind == "SCALED_IMU":
                msg = dialect.MAVLink_scaled_imu_message(
                    round(t * 1e3), 0, 0, -1000, *(round(v * 1000) for v in g), 0, 0, 0)
            else:
                msg = dialect.MAVLink_attitude_message(round(t * 1e3), 0, 0, 0, *g)
            offsets.append(fh.tell())
            fh.write(struct.pack(">Q", 2_000_000 + round(t * 1e6)) + msg.pack(mav))
    return offsets


def _ulog_msg(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def write_ulog(path: Path, t_s: np.ndarray, gyro: np.ndarray, topic: str = "sensor_combined"
               ) -> None:
    """A minimal ULog (spec: docs.px4.io 'ULog File Format'): header, flag bits, one
    format definition, one subscription, data messages. Timestamps in us."""
    out = bytearray(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", 0))
    out += _ulog_msg(b"B", bytes(16) + bytes(24))  # compat, incompat flags, offsets
    if topic == "sensor_combined":
        fmt = "sensor_combined:uint64_t timestamp;float[3] gyro_rad;float[3] accelerometer_m_s2;"
    else:
        fmt = f"{topic}:uint64_t timestamp;float x;float y;float z;"
    out += _ulog_msg(b"F", fmt.encode())
    out += _ulog_msg(b"I", bytes([len("char[5] ver_sw")]) + b"char[5] ver_swhello")
    out += _ulog_msg(b"A", struct.pack("<BH", 0, 1) + topic.encode())
    for t, g in zip(t_s, gyro, strict=True):
        if topic == "sensor_combined":
            body = struct.pack("<Q3f3f", round(t * 1e6), *g, 0.0, 0.0, -9.8)
        else:
            body = struct.pack("<Q3f", round(t * 1e6), *g)
        out += _ulog_msg(b"D", struct.pack("<H", 1) + body)
    path.write_bytes(bytes(out))


def write_mcap(path: Path, t_s: np.ndarray, gyro: np.ndarray, chunk_size: int = 4096) -> None:
    """An MCAP with burnout-style /imu/gyro JSON messages and a /log text topic, written
    by the mcap library's own Writer."""
    from mcap.writer import CompressionType, Writer

    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=chunk_size, compression=CompressionType.NONE)
        w.start(profile="", library="test")
        sid = w.register_schema("Gyro", "jsonschema", json.dumps({"type": "object"}).encode())
        cg = w.register_channel("/imu/gyro", "json", sid)
        cl = w.register_channel("/log", "json", sid)
        for i, (t, g) in enumerate(zip(t_s, gyro, strict=True)):
            ns = round(t * 1e9)
            w.add_message(cg, ns, json.dumps({"t_s": t, "x_rad_s": g[0], "y_rad_s": g[1],
                                              "z_rad_s": g[2], "nested": {"q": 1.5},
                                              "label": "x"}).encode(), ns, i)
        w.add_message(cl, 0, json.dumps({"text": "hello"}).encode(), 0, 0)
        w.finish()


def write_dataflash(path: Path, t_s: np.ndarray, gyro: np.ndarray) -> None:
    """A minimal ArduPilot DataFlash .bin (ArduPilot 'Log file format' docs): each record
    0xA3 0x95 type payload; FMT (128) defines itself, then IMU (type 129, QBffffff)."""
    def fmt(typ: int, length: int, name: str, form: str, cols: str) -> bytes:
        return (b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", typ, length, name.encode(),
                                              form.encode(), cols.encode()))

    out = bytearray(fmt(128, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns"))
    out += fmt(129, 3 + 8 + 1 + 24, "IMU", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ")
    for t, g in zip(t_s, gyro, strict=True):
        for inst in (0, 1):
            out += b"\xa3\x95\x81" + struct.pack("<QB6f", round(t * 1e6), inst, *g,
                                                 0.0, 0.0, -9.8 - inst)
    path.write_bytes(bytes(out))


_ULOG_FORMATS = {
    "sensor_combined": ("uint64_t timestamp;float[3] gyro_rad;float[3] accelerometer_m_s2;",
                        "<Q3f3f", lambda g: (*g, 0.0, 0.0, -9.8)),
    "vehicle_angular_velocity": ("uint64_t timestamp;float[3] xyz;", "<Q3f", tuple),
    "sensor_gyro": ("uint64_t timestamp;float x;float y;float z;", "<Q3f", tuple),
}


def write_ulog_topics(path: Path, topics: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """A ULog with several topics (same spec as `write_ulog`), each its own msg_id and
    instance 0, data messages interleaved in time order as a logger writes them."""
    out = bytearray(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", 0))
    out += _ulog_msg(b"B", bytes(16) + bytes(24))
    for name in topics:
        out += _ulog_msg(b"F", f"{name}:{_ULOG_FORMATS[name][0]}".encode())
    out += _ulog_msg(b"I", bytes([len("char[5] ver_sw")]) + b"char[5] ver_swhello")
    msgs = []
    for msg_id, (name, (t_s, gyro)) in enumerate(topics.items(), start=1):
        out += _ulog_msg(b"A", struct.pack("<BH", 0, msg_id) + name.encode())
        _, pack, vals = _ULOG_FORMATS[name]
        for t, g in zip(t_s, gyro, strict=True):
            body = struct.pack(pack, round(t * 1e6), *vals(tuple(float(v) for v in g)))
            msgs.append((t, msg_id, _ulog_msg(b"D", struct.pack("<H", msg_id) + body)))
    for _, _, m in sorted(msgs, key=lambda x: (x[0], x[1])):
        out += m
    path.write_bytes(bytes(out))
