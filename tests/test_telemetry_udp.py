"""Plain UDP format: round trip of both encodings, sequence gaps, a live run's datagrams."""

from __future__ import annotations

import socket
import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.scenario import load_scenario
from telemetry import udp_plain
from telemetry.runner import RunConfig, Runner

f32 = st.floats(width=32, allow_nan=False, allow_infinity=False)
triple = st.tuples(f32, f32, f32)
samples = st.builds(
    udp_plain.UdpSample,
    seq=st.integers(0, 2**32 - 1),
    t_s=st.floats(0, 1e6, allow_nan=False),
    gyro_rad_s=triple,
    yaw_gyro_rad=f32,
    accel_m_s2=triple,
    attitude_rad=triple,
    flags=st.integers(0, 1),
)


@given(samples)
def test_binary_round_trip(s):
    data = udp_plain.encode_binary(s)
    assert len(data) == udp_plain.SIZE == 60
    assert data[:4] == b"BRNT" and struct.unpack_from("<H", data, 4)[0] == 1
    assert udp_plain.decode(data) == s  # float32 values survive exactly


@given(samples)
def test_json_round_trip(s):
    data = udp_plain.encode_json(s)
    assert data.endswith(b"\n") and data.count(b"\n") == 1
    assert udp_plain.decode(data) == s


def test_decoder_rejects_junk():
    good = udp_plain.encode_binary(
        udp_plain.UdpSample(1, 0.0, (0, 0, 0), 0.0, (0, 0, 0), (0, 0, 0)))
    for bad in (b"", b"XXXX" + good[4:], good[:30], good[:4] + b"\x02\x00" + good[6:],
                b'{"format":"other"}', b"{not json"):
        with pytest.raises(ValueError):
            udp_plain.decode(bad)


def test_sequence_tracker_counts_gaps_reorders_and_wraps():
    tr = udp_plain.SequenceTracker()
    for seq in (10, 11, 14, 15, 13, 16):
        tr.feed(seq)
    assert tr.lost == 1 and tr.out_of_order == 1  # 12 lost, 13 late
    w = udp_plain.SequenceTracker()
    assert [w.feed(s) for s in (2**32 - 2, 2**32 - 1, 0, 2)] == [0, 0, 0, 1]


@pytest.mark.parametrize("fmt", ["binary", "json"])
def test_run_sends_one_datagram_per_sample(fmt):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    rx.settimeout(0.2)
    sc = load_scenario("normal").with_overrides({"duration_s": 0.3})
    cfg = RunConfig(sc, speed=None, mavlink=(), status="off", udp_format=fmt,
                    udp=f"127.0.0.1:{rx.getsockname()[1]}")
    summary = Runner(cfg).run()
    got = []
    try:
        while True:
            got.append(udp_plain.decode(rx.recvfrom(65536)[0]))
    except TimeoutError:
        pass
    rx.close()
    assert summary.udp_sent == 301
    tr = udp_plain.SequenceTracker()
    for s in got:
        tr.feed(s.seq)
    assert tr.lost == 0 and tr.received == 301
    assert [s.seq for s in got] == list(range(301))
    np.testing.assert_allclose([s.t_s for s in got], np.arange(301) / 1000.0, atol=1e-12)
    assert got[0].flags == udp_plain.FLAG_IDEAL
    assert got[100].gyro_rad_s[0] == pytest.approx(27.7, rel=1e-6)  # roll rate, float32
