"""The run loop's fast send path (issue 17) puts the same bytes on every link and in the
recording as the general path and as pymavlink itself.

On unsigned MAVLink 2 the vehicle packs ATTITUDE and HIGHRES_IMU from their field
values (telemetry.mavlink_frames.V2Frames) instead of building pymavlink messages, the
schedule answers for every stream at once (StreamSchedule.due_now), and a connected
udpout link sends through libc with the GIL held. References: pymavlink's own
`msg.pack` of the same values with the same sequence number; the general path of the
same vehicle (message objects, Sequencer.pack_for) on the same random samples; the
schedule's documented rule (the n-th message due once floor(t hz + 1e-6) reaches n,
compared with the last index sent); the bytes a loopback socket receives.
"""

from __future__ import annotations

import itertools
import math
import socket

import numpy as np
from helpers.vehicle import SCENARIO
from pymavlink.dialects.v20 import common as m2

from sim.instruments import ImuSample
from telemetry.attitude import Attitude, euler_to_quaternion
from telemetry.faults import FaultyLink, LinkFaults
from telemetry.links import (
    TCP_QUEUE_BYTES,
    Link,
    TcpInLink,
    UdpInLink,
    UdpOutLink,
    parse_endpoint,
)
from telemetry.mavlink_streams import STREAMS, StreamSchedule, default_rates
from telemetry.mavlink_vehicle import MavlinkVehicle, VehicleConfig

RATE_HZ = 1000.0


class MemoryLink(Link):
    """Frames sent are kept; nothing arrives."""

    def __init__(self) -> None:
        super().__init__()
        self.out: list[bytes] = []

    def send(self, data: bytes) -> bool:
        self.out.append(data)
        return True

    def poll(self) -> list[tuple[object, bytes]]:
        return []

    def close(self) -> None:
        pass

    @property
    def state(self) -> str:
        return "memory"


def _samples(n: int, seed: int) -> list[tuple[float, ImuSample, Attitude]]:
    """Random samples: wide, tiny, negative and zero values (zeros at the end of a
    payload are cut from a MAVLink 2 frame), and a dropout now and then."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        scale = 10.0 ** rng.integers(-6, 4)
        g = (rng.standard_normal(3) * scale).tolist()
        a = (rng.standard_normal(3) * scale).tolist()
        if k % 7 == 0:
            g[2] = 0.0  # ATTITUDE's last field: a trailing zero
        if k % 11 == 0:
            g = [0.0, 0.0, 0.0]
        gv = tuple(bool(x) for x in rng.random(3) > 0.02)
        av = tuple(bool(x) for x in rng.random(3) > 0.02)
        rd = ImuSample((g[0], g[1], g[2]), (a[0], a[1], a[2]), float(rng.standard_normal()),
                       gv, av)  # type: ignore[arg-type]
        roll, pitch, yaw = (rng.uniform(-math.pi, math.pi, 3)).tolist()
        out.append((k / RATE_HZ, rd, Attitude(roll, pitch, yaw,
                                                euler_to_quaternion(roll, pitch, yaw))))
    return out


def _run(samples, *, fast: bool, nlinks: int = 3, **config):
    """Feed `samples` to a vehicle (fast path on or off); now and then an answer to one
    link only (as a request's reply: that link and the recorder), so the destinations'
    sequence numbers differ, and a rate change half-way."""
    links: list[Link] = [MemoryLink() for _ in range(nlinks)]
    cfg = VehicleConfig(rates_hz=(("ATTITUDE", RATE_HZ), ("HIGHRES_IMU", RATE_HZ)), **config)
    v = MavlinkVehicle(links, cfg, dict(SCENARIO), clock=lambda: 1.7e9)
    if not fast:
        v._fast = None  # the general path: pymavlink messages, Sequencer.pack_for
    recorded: list[tuple[float, bytes, str]] = []
    v.set_recorder(lambda t, frame, name: recorded.append((t, frame, name)))
    for k, (t, rd, att) in enumerate(samples):
        v.on_sample(t, None, rd, att)  # type: ignore[arg-type]  # (no observation needed)
        if k % 37 == 5:
            v._send(v.enc.statustext_encode(6, b"reply"), (k % nlinks, nlinks))
        if k == len(samples) // 2:
            v.set_rate("ATTITUDE", 333.0)
    return v, links, recorded


def test_fast_and_general_paths_put_the_same_bytes_everywhere():
    samples = _samples(1500, seed=17)
    v_fast, fast_links, fast_rec = _run(samples, fast=True)
    v_gen, gen_links, gen_rec = _run(samples, fast=False)
    assert v_fast._fast is not None and v_gen._fast is None
    for i, (a, b) in enumerate(zip(fast_links, gen_links, strict=True)):
        assert len(a.out) == len(b.out), f"link {i}: frame counts differ"
        for j, (fa, fb) in enumerate(zip(a.out, b.out, strict=True)):
            assert fa == fb, f"link {i}, frame {j}: {fa.hex()} != {fb.hex()}"
    assert fast_rec == gen_rec
    assert v_fast.counts == v_gen.counts
    # The sequence numbers went round (256) and the destinations' differ.
    assert v_fast.counts["HIGHRES_IMU"] > 512
    seqs = {enc.seq for enc in v_fast.sequencer.encoders}
    assert len(seqs) > 1


def _parse(frames: list[bytes]) -> list:
    p = m2.MAVLink(None)
    out = []
    for f in frames:
        msgs = p.parse_buffer(f) or []
        assert len(msgs) == 1 and msgs[0].get_type() != "BAD_DATA", f.hex()
        out.append(msgs[0])
    return out


def test_frames_are_pymavlinks_own_packing_of_the_sample():
    samples = _samples(600, seed=3)
    _v, links, recorded = _run(samples, fast=True, nlinks=2)
    by_ms = {round(t * 1e3): (rd, att) for t, rd, att in samples}
    by_us = {round(t * 1e6): (rd, att) for t, rd, att in samples}
    enc = m2.MAVLink(None, srcSystem=1, srcComponent=1)
    checked = dropouts = 0
    for frames in [lk.out for lk in links] + [[f for _t, f, _n in recorded]]:
        msgs = _parse(frames)
        seqs = [m.get_seq() for m in msgs]
        # Every destination's frames carry consecutive sequence numbers (mod 256).
        assert all((b - a) % 256 == 1 for a, b in itertools.pairwise(seqs))
        for frame, m in zip(frames, msgs, strict=True):
            enc.seq = m.get_seq()
            if m.get_type() not in ("ATTITUDE", "HIGHRES_IMU"):
                continue
            rd, att = (by_ms[m.time_boot_ms] if m.get_type() == "ATTITUDE"
                       else by_us[m.time_usec])
            # A dropped channel is sent as 0 with its fields_updated bit cleared (bits
            # 0-2 accel x y z, 3-5 gyro x y z): the general path's FastMessage.
            gyro = [v if ok else 0.0 for v, ok in zip(rd.gyro_rad_s, rd.gyro_valid,
                                                      strict=True)]
            accel = [v if ok else 0.0 for v, ok in zip(rd.accel_m_s2, rd.accel_valid,
                                                       strict=True)]
            bits = sum(1 << i for i, ok in enumerate((*rd.accel_valid, *rd.gyro_valid)) if ok)
            if m.get_type() == "ATTITUDE":
                want = enc.attitude_encode(m.time_boot_ms, att.roll_rad, att.pitch_rad,
                                           att.yaw_rad, *gyro)
            else:
                want = enc.highres_imu_encode(m.time_usec, *accel, *gyro,
                                              0, 0, 0, 0, 0, 0, 0, bits)
            assert bytes(want.pack(enc)) == frame
            checked += 1
            dropouts += not rd.all_valid
    assert checked > 2000 and dropouts > 100


def test_signed_and_mavlink1_vehicles_take_the_general_path():
    # Their frames are not what V2Frames packs (a signature; the MAVLink 1 header).
    for config in ({"signing_key": bytes(range(32))}, {"mavlink_version": 1}):
        v, links, _rec = _run(_samples(50, seed=5), fast=True, nlinks=1, **config)
        assert v._fast is None
        magic = 0xFD if config.get("mavlink_version", 2) == 2 else 0xFE
        assert links[0].out and all(f[0] == magic for f in links[0].out)
        if "signing_key" in config:
            assert all(f[2] & 0x01 for f in links[0].out)  # the signed flag on every frame


def _reference_due(rates: dict[str, float], last: dict[str, int], name: str,
                   t_s: float) -> bool:
    """The schedule's rule as documented (StreamSchedule): interval indices compared."""
    hz = rates[name]
    if hz <= 0:
        return False
    idx = math.floor(t_s * hz + 1e-6)
    if name in last and idx <= last[name]:
        return False
    last[name] = idx
    return True


def test_due_now_follows_the_interval_index_rule():
    rng = np.random.default_rng(11)
    defaults = default_rates(hil=True, flight=True)
    s = StreamSchedule(defaults, lambda name: 20, 21)
    rates = dict(defaults)
    last: dict[str, int] = {}
    t = 0.0
    names = [st.name for st in STREAMS]
    for k in range(20000):
        t += float(rng.choice([1e-3, 2.5e-4, 1e-3 / 3, 0.0137]))
        if k % 1500 == 700:  # a rate change, as a PARAM_SET makes it
            name = names[int(rng.integers(len(names)))]
            hz = float(rng.choice([0.0, 1.0, 50.0, 333.0, 4000.0]))
            s.set_rate(name, hz, t)
            rates[name] = hz
            last[name] = math.floor(t * hz + 1e-6)
        want = [n for n in names if _reference_due(rates, last, n, t)]
        assert s.due_now(t) == want, (k, t)


def test_due_now_at_the_exact_interval_boundary():
    # floor(t hz + 1e-6) reaching the next index exactly (t hz + 1e-6 an integer) is due.
    s = StreamSchedule({"SYSTEM_TIME": 1.0}, lambda name: 20, 21)
    assert s.due_now(0.0) == ["SYSTEM_TIME"]
    t = 1.0 - 1e-6
    assert t * 1.0 + 1e-6 == 1.0
    assert s.due_now(t - 1e-9) == []
    assert s.due_now(t) == ["SYSTEM_TIME"]
    assert s.due_now(t) == []


def test_udpout_sends_the_same_datagrams_and_counts_refusals():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5.0)
    link = FaultyLink(UdpOutLink(parse_endpoint(f"udpout:127.0.0.1:{rx.getsockname()[1]}")),
                      LinkFaults(), lambda: np.random.default_rng(0), lambda: 0.0)
    data = [bytes([0xFD, n % 256]) + bytes(i % 256 for i in range(n)) for n in range(1, 300, 7)]
    for d in data:
        assert link.send(d)
    assert [rx.recv(65535) for _ in data] == data
    assert (link.sent_frames, link.inner.sent_frames, link.counts.delivered) == (len(data),) * 3
    rx.close()  # nobody listens now: the kernel answers "port unreachable"
    results = [link.send(b"\xfd\x01") for _ in range(20)]
    assert not all(results)
    refused = results.count(False)
    assert link.inner.refused_frames == refused and link.dropped_frames == refused
    link.close()
    assert not link.send(b"\xfd\x02")  # a closed link sends nothing, raises nothing


def test_tcp_keeps_the_byte_stream_whole_through_partial_sends():
    # A client that does not read: the kernel takes part of a frame, then nothing; the
    # link queues the rest (bounded) and drops whole frames. Once the client reads, it
    # gets exactly the accepted frames, in order, none cut.
    link = TcpInLink(parse_endpoint("tcpin:127.0.0.1:0"))
    client = socket.create_connection(link.address, timeout=5.0)
    try:
        for _ in range(1000):  # the server accepts on a poll (bounded: a hang fails)
            link.poll()
            if link.clients:
                break
        assert link.clients
        accepted, refused, k = [], 0, 0
        while refused < 3:
            frame = bytes([0xFD, k % 256]) + k.to_bytes(4, "little") * 50
            k += 1
            if link.send(frame):
                accepted.append(frame)
            else:
                refused += 1
        assert len(accepted) * len(accepted[0]) > TCP_QUEUE_BYTES  # the kernel took some
        want = b"".join(accepted)
        got = bytearray()
        while len(got) < len(want):
            data = client.recv(65536)
            assert data, "the server closed the stream"
            got += data
            link.poll()  # flushes what is queued as room appears
        assert bytes(got) == want
    finally:
        client.close()
        link.close()


def _poll_until(link, n: int = 1) -> list:
    got: list = []
    for _ in range(100000):  # bounded: a datagram lost on loopback fails the test
        got += link.poll()
        if len(got) >= n:
            return got
    raise AssertionError("nothing arrived")


def test_udpin_answers_its_peer_through_the_libc_sendto():
    now = [0.0]
    link = UdpInLink(parse_endpoint("udpin:127.0.0.1:0"), clock=lambda: now[0])
    a, b = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    for s in (a, b):
        s.bind(("127.0.0.1", 0))
        s.settimeout(5.0)
    try:
        assert not link.send(b"\xfd\x00")  # no peer yet: dropped
        a.sendto(b"hello", link.address)
        assert _poll_until(link) == [(a.getsockname(), b"hello")]
        data = [bytes([0xFD, n]) + bytes(n) for n in range(1, 60, 3)]
        assert all(link.send(d) for d in data)
        assert [a.recv(65535) for _ in data] == data
        now[0] += UdpInLink.PEER_TIMEOUT_S + 1.0  # a silent peer: the next talker takes over
        b.sendto(b"hi", link.address)
        assert _poll_until(link) == [(b.getsockname(), b"hi")]
        assert link.send(data[0]) and b.recv(65535) == data[0]
        assert link.sent_frames == len(data) + 1 and link.peer_changes == 1
    finally:
        a.close()
        b.close()
        link.close()
