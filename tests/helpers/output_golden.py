"""Digest of everything a `burnout run` puts out, for the before/after golden of issue 17.

A fixed run (`golden_config`: scenario, seed, sensors, sensor and link faults, streams,
plain UDP, MCAP) at `--speed max` is captured on loopback sockets and in its MCAP file,
and reduced to one SHA-256 per channel of what a seed fixes:

- the MAVLink frames received on each link, decoded, per message type: every field but
  the wire's sequence numbers and timestamps (time_usec, time_boot_ms, time_unix_usec:
  the conformance issue may change those), in arrival order;
- the plain-UDP datagrams, decoded (every field but the datagram counter);
- the MCAP messages per topic, in file order: the JSON data without the wall-clock
  stamps (/tf and /log "timestamp") and, for /mavlink/frames, the frame decoded as above
  (no seq, no time fields); no log or publish times, no metadata (dates, versions).

Counts are kept beside the hashes so that a difference says where it is. Used by
fixtures/golden/make_output_golden.py (writes the fixture from the code of the day) and
tests/test_output_golden.py (compares a run of the code under test with it).
"""

from __future__ import annotations

import base64
import hashlib
import json
import socket
import tempfile
import threading
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

# Fields a seed does not fix or that the wire conformance may change.
TIME_FIELDS = frozenset({"time_usec", "time_boot_ms", "time_unix_usec"})
SENSOR_FAULTS = "gyro.y:dropout@0.30-0.34; accel.z:nan@0.5-0.52; gyro.x:bias=2deg/s@0.7-"
LINK_FAULTS = "loss=0.03,dup=0.02,reorder=0.02:3,ber=2e-5,latency=3ms,jitter=1ms:normal"


def golden_config(udp_link: int, udp_faulty: int, plain_udp: int, mcap: str, *,
                  duration_s: float = 1.5, rate_hz: float = 1000.0, speed=None):
    """The golden run: case `normal`, seed 7, mems-typical sensors with sensor faults, one
    clean and one faulty udpout link, ATTITUDE + HIGHRES_IMU every sample, SCALED_IMU and
    ATTITUDE_QUATERNION at their defaults, plain UDP (binary) and MCAP."""
    from sim.scenario import load_scenario
    from telemetry.faults import parse_fault_option
    from telemetry.run_config import RunConfig

    sc = load_scenario("normal").with_overrides(
        {"duration_s": duration_s, "rate_hz": rate_hz, "seed": 7})
    clean = f"udpout:127.0.0.1:{udp_link}"
    faulty = f"udpout:127.0.0.1:{udp_faulty}"
    return RunConfig(
        sc, speed=speed, mavlink=(clean, faulty),
        stream_rates=(("ATTITUDE", rate_hz), ("HIGHRES_IMU", rate_hz)),
        udp=f"127.0.0.1:{plain_udp}", mcap=mcap, sensors="mems-typical",
        sensor_faults=SENSOR_FAULTS, status="off",
        faults=(parse_fault_option(f"{faulty}@{LINK_FAULTS}"),),
    )


class _Capture:
    """Datagrams arriving at a loopback port, read on a thread (large receive buffer)."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUFFORCE, 64 << 20)
        except (OSError, AttributeError):
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 64 << 20)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.data: list[bytes] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while True:
            try:
                self.data.append(self.sock.recv(65535))
            except TimeoutError:
                if self._stop.is_set():
                    return

    def close(self) -> list[bytes]:
        self._stop.set()  # the loop ends once the socket has been quiet for 0.2 s
        self._thread.join()
        self.sock.close()
        return self.data


def _fields(msg) -> list:
    out = [msg.get_type()]
    for name in msg.get_fieldnames():
        if name in TIME_FIELDS:
            continue
        v = getattr(msg, name)
        out.append([name, v.hex() if isinstance(v, (bytes, bytearray)) else v])
    return out


def _decode_frames(datagrams: list[bytes]) -> list:
    """Every MAVLink message of the datagrams, decoded; a frame the CRC rejects (bit
    errors on the faulty link) is kept as BAD_DATA with its bytes minus the header."""
    p = mavlink2.MAVLink(None)
    p.robust_parsing = True
    out = []
    for d in datagrams:
        for m in p.parse_buffer(d) or []:
            if m.get_type() == "BAD_DATA":
                out.append(["BAD_DATA", len(m.data)])
            else:
                out.append(_fields(m))
    return out


def _digest(items: list) -> dict[str, object]:
    """Per message type (first element): count and SHA-256 of the JSON of the items."""
    by: dict[str, list] = {}
    for it in items:
        by.setdefault(it[0], []).append(it)
    return {k: {"n": len(v), "sha256": hashlib.sha256(
        json.dumps(v, sort_keys=True, allow_nan=True).encode()).hexdigest()}
        for k, v in sorted(by.items())}


def _mcap_items(path: Path) -> list:
    from mcap.reader import make_reader

    items = []
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            o = json.loads(message.data)
            topic = channel.topic
            if topic in ("/tf", "/log"):
                o.pop("timestamp", None)
            if topic == "/link/faults":
                o.pop("seq", None)  # the wire's sequence number of the frame
                o.pop("endpoint")  # the capture's port, different every run
            if topic == "/mavlink/frames":
                frame = base64.b64decode(o.pop("data"))
                o.pop("seq")
                o["decoded"] = _decode_frames([frame])
            items.append([topic, o])
    return items


def run_digest(**kwargs) -> dict[str, object]:
    """Run the golden configuration (keyword arguments: `golden_config`'s) and digest
    its outputs."""
    from telemetry.runner import Runner
    from telemetry.udp_plain import decode

    caps = [_Capture() for _ in range(3)]
    with tempfile.TemporaryDirectory() as tmp:
        mcap = Path(tmp) / "golden.mcap"
        cfg = golden_config(caps[0].port, caps[1].port, caps[2].port, str(mcap), **kwargs)
        runner = Runner(cfg)
        summary = runner.run()
        sent = [lk.sent_frames for lk in runner.links]
        got = [c.close() for c in caps]
        mcap_items = _mcap_items(mcap)
    plain = []
    for d in got[2]:
        s = decode(d)
        values = dataclass_values(s)
        values.pop("seq", None)
        plain.append(["udp", values])
    return {
        "samples": summary.samples,
        "received": [len(got[0]), len(got[1]), len(got[2])],
        "sent": [*sent, summary.udp_sent],
        "link_clean": _digest(_decode_frames(got[0])),
        "link_faulty": _digest(_decode_frames(got[1])),
        "plain_udp": _digest(plain),
        "mcap": _digest(mcap_items),
        "mcap_dropped": summary.mcap.dropped if summary.mcap else None,
    }


def dataclass_values(obj) -> dict:
    import dataclasses

    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        out[f.name] = dataclass_values(v) if dataclasses.is_dataclass(v) else (
            list(v) if isinstance(v, tuple) else v)
    return out
