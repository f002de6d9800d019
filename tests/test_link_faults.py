"""Link fault injection (telemetry/faults.py): statistics against the spec, repeatability.

Tolerances: a rate estimated from N independent frames has standard error
sqrt(p (1 - p) / N); the bounds below are about 5 standard errors, so a correct
implementation fails about once in a million runs while a wrong one (say a factor 1.2
off) fails every time. Burst statistics follow the Gilbert-Elliott chain's closed forms:
loss fraction = pi_bad, burst length geometric with mean 1 / P(bad -> good).
"""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2
from scipy import stats

from telemetry.faults import (
    FaultSpecError,
    FaultyLink,
    LinkFaults,
    assign,
    fault_rngs,
    flip_bits,
    frame_holders,
    frame_ids,
    holding,
    parse_fault_option,
    parse_link_faults,
)
from telemetry.links import Endpoint, Link


class Capture(Link):
    """An inner link that keeps what reaches the wire."""

    def __init__(self) -> None:
        super().__init__()
        self.endpoint = Endpoint("udpout", "127.0.0.1", 14550)
        self.frames: list[bytes] = []
        self.times: list[float] = []
        self.clock = lambda: 0.0
        self.incoming: list[tuple[object, bytes]] = []

    def send(self, data: bytes) -> bool:
        self.frames.append(data)
        self.times.append(self.clock())
        return True

    def poll(self) -> list[tuple[object, bytes]]:
        out, self.incoming = self.incoming, []
        return out

    def close(self) -> None:
        pass

    @property
    def state(self) -> str:
        return "capture"


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def numbered(i: int) -> bytes:
    """A frame that carries its own index (not MAVLink: the faults do not care)."""
    return i.to_bytes(4, "little") + b"\x00" * 16


def make(spec: str, seed: int = 1) -> tuple[FaultyLink, Capture, Clock, list]:
    inner, clock, events = Capture(), Clock(), []
    inner.clock = clock
    link = FaultyLink(inner, parse_link_faults(spec), np.random.default_rng(seed), clock,
                      events.append)
    return link, inner, clock, events


def run_frames(link: FaultyLink, clock: Clock, n: int, dt_s: float) -> None:
    for i in range(n):
        clock.t = i * dt_s
        link.send(numbered(i))
        link.pump()
    i = n
    while link.held_frames and i < 10 * n + 100_000:  # keep the clock going until all is out
        clock.t = i * dt_s
        link.pump()
        i += 1
    assert link.held_frames == 0


def indices(frames: list[bytes]) -> list[int]:
    return [int.from_bytes(f[:4], "little") for f in frames]


N = 100_000


@pytest.mark.slow
def test_independent_loss_rate() -> None:
    link, inner, clock, events = make("loss=0.1")
    run_frames(link, clock, N, 0.001)
    lost = 1 - len(inner.frames) / N
    assert abs(lost - 0.1) < 5 * np.sqrt(0.1 * 0.9 / N)
    assert sum(e.kind == "loss" for e in events) == N - len(inner.frames)
    # Independent: a lost frame does not make the next loss likelier (lag-1 correlation).
    got = np.zeros(N, bool)
    got[indices(inner.frames)] = True
    r = np.corrcoef(~got[:-1], ~got[1:])[0, 1]
    assert abs(r) < 5 / np.sqrt(N)


@pytest.mark.slow
def test_burst_loss_matches_gilbert_elliott() -> None:
    rate, mean_len = 0.1, 8.0
    link, inner, clock, events = make(f"burst={rate}:{mean_len}")
    run_frames(link, clock, N, 0.001)
    got = np.zeros(N, bool)
    got[indices(inner.frames)] = True
    lost = ~got
    # Burst lengths: runs of consecutive losses.
    edges = np.diff(np.concatenate([[0], lost.astype(int), [0]]))
    lengths = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    n_bursts = len(lengths)
    # About N * rate / mean_len = 1250 bursts; geometric lengths have SD sqrt(L (L - 1)).
    se_len = np.sqrt(mean_len * (mean_len - 1) / n_bursts)
    assert abs(lengths.mean() - mean_len) < 5 * se_len
    # The loss fraction of a bursty process converges more slowly: its variance is
    # that of the number of bursts (Poisson-like) times the squared mean length.
    se_rate = rate * np.sqrt(2.0 / n_bursts)
    assert abs(lost.mean() - rate) < 5 * se_rate
    # Geometric, not fixed-length: lengths 1 and > 2 L both occur.
    assert (lengths == 1).any() and (lengths > 2 * mean_len).any()
    assert sum(e.kind == "burst" for e in events) == lost.sum()


@pytest.mark.parametrize("kind", ["normal", "uniform", "exponential"])
def test_latency_distribution(kind: str) -> None:
    latency, jitter, dt = 0.05, 0.01, 1e-4  # the clock steps 0.1 ms: quantisation 0.1 ms
    link, inner, clock, events = make(f"latency=50ms,jitter=10ms:{kind}")
    n = 20_000
    run_frames(link, clock, n, dt)
    sent = {i: i * dt for i in range(n)}
    delays = np.array([t - sent[i] for i, t in zip(indices(inner.frames), inner.times,
                                                   strict=True)])
    assert len(delays) == n  # latency alone loses nothing
    # Drawn delays recorded in the events equal the observed ones to the clock step.
    drawn = np.array([e.detail["delay_s"] for e in events if e.kind == "delay"])
    assert len(drawn) == n
    if kind == "normal":
        ref = stats.norm(latency, jitter)
    elif kind == "uniform":
        ref = stats.uniform(latency - jitter, 2 * jitter)
    else:
        ref = stats.expon(latency, jitter)
    # Kolmogorov-Smirnov against the stated distribution (clipping at 0 is 5 SD away).
    assert stats.kstest(drawn, ref.cdf).pvalue > 1e-4
    assert abs(np.mean(delays) - ref.mean()) < 5 * ref.std() / np.sqrt(n) + dt
    assert np.all(delays >= drawn.min() - 1e-9)
    # Jitter reorders frames closer than the jitter, as netem does.
    order = indices(inner.frames)
    assert order != sorted(order)


def test_fixed_latency_keeps_order_and_delay() -> None:
    link, inner, clock, _ = make("latency=0.02s")
    run_frames(link, clock, 1000, 0.001)
    assert indices(inner.frames) == list(range(1000))
    delays = np.array(inner.times[:990]) - np.arange(990) * 0.001
    assert np.allclose(delays, 0.02, atol=1e-9)


@pytest.mark.slow
def test_duplication_rate() -> None:
    link, inner, clock, events = make("dup=0.05")
    run_frames(link, clock, N, 0.001)
    extra = len(inner.frames) - N
    assert abs(extra / N - 0.05) < 5 * np.sqrt(0.05 * 0.95 / N)
    idx = indices(inner.frames)
    counts = np.bincount(idx, minlength=N)
    assert counts.min() == 1 and counts.max() == 2
    assert sum(e.kind == "duplicate" for e in events) == extra


@pytest.mark.slow
def test_reordering_within_window() -> None:
    p, window = 0.05, 4
    link, inner, clock, events = make(f"reorder={p}:{window}")
    run_frames(link, clock, N, 0.001)
    idx = np.array(indices(inner.frames))
    assert sorted(idx.tolist()) == list(range(N))  # nothing lost, nothing added
    pos = np.empty(N, int)
    pos[idx] = np.arange(N)
    held = {e.frame: int(e.detail["behind"]) for e in events if e.kind == "reorder"}
    assert abs(len(held) / N - p) < 5 * np.sqrt(p * (1 - p) / N)
    # A held frame comes out behind exactly its K later frames that were not held
    # themselves (K drawn on 1..W).
    is_held = np.zeros(N, bool)
    is_held[list(held)] = True
    for i, k in list(held.items())[:2000]:
        before = idx[:pos[i]]
        assert np.sum((before > i) & ~is_held[before]) == k
    # The hold draws are uniform on 1..W.
    assert set(held.values()) == set(range(1, window + 1))


def test_outage_window_both_directions() -> None:
    link, inner, clock, events = make("outage=2-3,outage=5-5.5")
    for i in range(7000):
        clock.t = i * 0.001
        inner.incoming = [("gcs", b"hello")]
        got = link.poll()
        in_window = 2 <= clock.t < 3 or 5 <= clock.t < 5.5
        assert got == ([] if in_window else [("gcs", b"hello")])
        link.send(numbered(i))
    t_sent = np.array(indices(inner.frames)) * 0.001
    assert not np.any((t_sent >= 2) & (t_sent < 3)) and not np.any((t_sent >= 5) & (t_sent < 5.5))
    assert len(inner.frames) == 7000 - 1000 - 500
    assert sum(e.kind == "outage" for e in events) == 1500
    assert sum(e.kind == "uplink-outage" for e in events) == 1500


def test_forced_outage_parameter() -> None:
    link, inner, _clock, _ = make("")
    assert link.set_param("FLT_OUTAGE", 1.0)
    link.send(numbered(0))
    assert inner.frames == [] and link.param_value("FLT_OUTAGE") == 1.0
    assert link.set_param("FLT_OUTAGE", 0.0)
    link.send(numbered(1))
    assert indices(inner.frames) == [1]


def test_bandwidth_cap_like_a_sik_radio() -> None:
    # 57600 baud, 8N1: 5760 B/s. Offer 100-byte frames at 100 per second (10 kB/s).
    link, inner, clock, events = make("baud=57600,buffer=2048")
    frame = bytes(100)
    dt = 0.01
    for i in range(3000):  # 30 s
        clock.t = i * dt
        link.send(frame)
        link.pump()
        assert link._radio_bytes <= 2048  # the radio's buffer bound holds at every step
    delivered = np.array(inner.times)
    steady = delivered[(delivered > 5) & (delivered < 25)]
    throughput = len(steady) * 100 / 20.0
    assert abs(throughput - 5760) / 5760 < 0.02  # the sample clock quantises to 10 ms
    dropped = sum(e.kind == "bandwidth" for e in events)
    assert dropped == 3000 - len(inner.frames) - link.held_frames
    assert abs(dropped / 3000 - (1 - 5760 / 10000)) < 0.02
    assert link.bytes_per_s == 5760  # the vehicle sees the radio's rate and fits its streams


def test_corrupted_frames_fail_the_crc_of_a_pymavlink_receiver() -> None:
    enc = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [enc.attitude_encode(i, 0.1, 0.2, 0.3, 0.01, 0.02, 0.03).pack(enc)
              for i in range(20_000)]
    rng = np.random.default_rng(3)
    rx = mavlink2.MAVLink(None)
    rx.robust_parsing = True
    good_times, corrupted = [], 0
    for f in frames:
        # One frame per parse call: a corrupted length field cannot swallow the next frame.
        g, bits = flip_bits(f, 1e-3, rng)
        corrupted += bits > 0
        # What a ground station accepts: a known message whose CRC checked out
        # (a flipped message id gives pymavlink's UNKNOWN_<id>, which it cannot check).
        msgs = [m for m in (rx.parse_buffer(g) or []) if m.get_type() == "ATTITUDE"]
        rx = mavlink2.MAVLink(None)
        rx.robust_parsing = True
        if bits == 0:
            assert len(msgs) == 1
        else:
            # X.25 CRC-16 catches every 1- and 2-bit error and every odd count; with a
            # BER of 1e-3 on 40-byte frames nearly all corrupted frames have 1-2 bits.
            assert msgs == [] or bits >= 4
        good_times += [m.time_boot_ms for m in msgs]
    # The corrupted fraction matches 1 - (1 - ber)^(8 n).
    expect = 1 - (1 - 1e-3) ** (8 * len(frames[0]))
    assert abs(corrupted / len(frames) - expect) < 5 * np.sqrt(expect * (1 - expect) / 20_000)


def test_ber_in_the_link_records_bits() -> None:
    link, inner, clock, events = make("ber=1e-3")
    run_frames(link, clock, 20_000, 0.001)
    ev = [e for e in events if e.kind == "corrupt"]
    n_bits = sum(int(e.detail["bits"]) for e in ev)
    total_bits = 20_000 * 20 * 8
    assert abs(n_bits / total_bits - 1e-3) < 5 * np.sqrt(1e-3 / total_bits)
    changed = sum(f != numbered(i) for i, f in zip(range(20_000), inner.frames, strict=True)
                  if len(f) == 20)
    assert changed == len(ev)


def test_same_seed_same_faults_and_other_seed_differs() -> None:
    spec = "loss=0.05,burst=0.05:4,latency=20ms,jitter=5ms,dup=0.02,reorder=0.02,ber=1e-4"

    def sequence(seed: int) -> tuple[list, list]:
        link, inner, clock, events = make(spec, seed)
        run_frames(link, clock, 5000, 0.001)
        return [e.as_dict() for e in events], inner.frames

    a, b, c = sequence(7), sequence(7), sequence(8)
    assert a == b
    assert a[0] != c[0]


def test_fault_rngs_are_independent_per_link_and_seeded() -> None:
    a = [g.random() for g in fault_rngs(5, 3)]
    assert a == [g.random() for g in fault_rngs(5, 3)]
    assert len(set(a)) == 3 and a != [g.random() for g in fault_rngs(6, 3)]


def test_no_faults_is_a_pass_through() -> None:
    link, inner, clock, events = make("")
    run_frames(link, clock, 100, 0.001)
    assert indices(inner.frames) == list(range(100)) and events == []


def test_frame_ids_reads_mavlink_headers() -> None:
    enc = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    enc.seq = 41
    f = enc.highres_imu_encode(0, *([0.0] * 13), 0).pack(enc)
    assert frame_ids(f) == (41, mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU)
    assert frame_ids(b"\x00\x01") == (-1, -1)


# ----- the spec ----------------------------------------------------------------------

def test_parse_full_spec_and_round_trip() -> None:
    f = parse_link_faults("loss=0.05, burst=0.1:8,latency=80ms,jitter=20ms:exponential,"
                          "dup=0.01,reorder=0.02:4,ber=1e-5,outage=20-21.5,outage=10-12,"
                          "baud=57600,buffer=4096")
    assert f == LinkFaults(loss=0.05, burst_rate=0.1, burst_len=8.0, latency_s=0.08,
                           jitter_s=0.02, jitter_kind="exponential", dup=0.01, reorder=0.02,
                           reorder_window=4, ber=1e-5, outages=((10.0, 12.0), (20.0, 21.5)),
                           baud=57600.0, buffer_bytes=4096)
    assert parse_link_faults(f.text()) == f
    assert not parse_link_faults("").active


@pytest.mark.parametrize(("text", "needle"), [
    ("loss=1.5", "'loss=1.5': expected a probability in [0, 1]"),
    ("loss", "'loss': expected KEY=VALUE"),
    ("burst=0.1", "expected burst=RATE:MEAN_LENGTH"),
    ("burst=0.1:0.5", "mean burst length >= 1"),
    ("latency=fast", "expected a duration such as 50ms"),
    ("jitter=5ms:cauchy", "expected jitter=DURATION[:normal|uniform|exponential]"),
    ("outage=5-2", "expected 0 <= T1 < T2"),
    ("reorder=0.1:0", "window of 1 or more"),
    ("baud=-3", "baud rate > 0"),
    ("buffer=4096", "buffer= needs baud="),
    ("drop=0.1", "unknown fault 'drop'"),
    ("loss=0.1,loss=0.2", "loss given twice"),
    ("loss=nan", "expected a probability"),
])
def test_parse_errors_are_one_line_and_name_the_item(text: str, needle: str) -> None:
    with pytest.raises(FaultSpecError) as exc:
        parse_link_faults(text)
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_per_endpoint_assignment() -> None:
    urls = ["udpout:127.0.0.1:14550", "udpout:127.0.0.1:14551"]
    opts = [parse_fault_option("udpout:127.0.0.1:14551@loss=0.2")]
    a = assign(opts, urls)
    assert not a[0].active and a[1].loss == 0.2
    both = assign([parse_fault_option("latency=10ms"), *opts], urls)
    assert both[0].latency_s == 0.01 and both[1].loss == 0.2 and both[1].latency_s == 0
    with pytest.raises(FaultSpecError, match="no such endpoint among the links"):
        assign([parse_fault_option("udpout:127.0.0.1:9@loss=0.1")], urls)
    with pytest.raises(FaultSpecError, match="two fault specs for all links"):
        assign([parse_fault_option("loss=0.1"), parse_fault_option("dup=0.1")], urls)


def test_runtime_parameters_change_the_spec() -> None:
    link, inner, clock, _events = make("loss=0.5")
    assert link.set_param("FLT_LOSS", 0.0)
    assert link.set_param("FLT_LATENCY_MS", 30.0)
    assert link.faults.latency_s == pytest.approx(0.03)
    assert link.param_value("FLT_LATENCY_MS") == pytest.approx(30.0)
    assert not link.set_param("FLT_LOSS", 2.0) and not link.set_param("FLT_NOPE", 0.0)
    run_frames(link, clock, 100, 0.001)
    assert len(inner.frames) == 100


def test_frame_holders_are_the_links_with_faults_on_or_frames_held() -> None:
    # The run loop polls only these for held frames (telemetry.runner): a link without
    # faults sends at once and is not one; a latency makes it one (set as FLT_LATENCY_MS
    # does); turned off with frames still held it stays one until they are out.
    link, inner, clock, _ = make("")
    plain = Capture()
    assert frame_holders([link, plain]) == []
    link.send(numbered(0))
    assert indices(inner.frames) == [0]
    assert link.set_param("FLT_LATENCY_MS", 50.0)
    assert frame_holders([link, plain]) == [link] and not holding([link])
    link.send(numbered(1))
    assert holding([link]) and inner.frames[-1:] == [numbered(0)]
    assert link.set_param("FLT_LATENCY_MS", 0.0)
    assert frame_holders([link]) == [link]  # frame 1 is still held
    clock.t = 1.0
    link.pump()
    assert indices(inner.frames) == [0, 1] and frame_holders([link]) == []
