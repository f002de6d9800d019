"""Fuzzing the MAVLink input path: random and mutated frames into the vehicle.

Most of the frames go through `MavlinkVehicle.service()` itself, from an in-process link
whose `poll()` hands over datagrams (the same parsers, the same `_handle`, only the
socket is missing, so that 100,000 frames take seconds); a smaller part goes through
real loopback sockets (udpin and tcpin). Valid frames are built by pymavlink's own
encoders (MAVLink 1 and 2, unsigned, signed with the vehicle's key, signed with a wrong
key), then mutated: bit flips, truncations, splices of two frames, lying length fields,
random bytes. Everything is seeded (numpy Generator), so a failure reproduces exactly.

What must hold: no exception leaves `service()`; the vehicle still answers a valid
request afterwards; traced memory does not keep growing; a frame whose CRC is wrong
never changes a parameter; with signing on, nothing unsigned or wrongly signed
changes the vehicle.
"""

from __future__ import annotations

import socket
import time
import tracemalloc
from collections import deque
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from helpers.vehicle import SCENARIO
from pymavlink.dialects.v10 import common as m1
from pymavlink.dialects.v20 import common as m2

from telemetry.links import (
    MAX_TCP_CLIENTS,
    TCP_QUEUE_BYTES,
    Endpoint,
    Link,
    TcpInLink,
    UdpInLink,
    parse_endpoint,
)
from telemetry.mavlink_vehicle import MAX_PARSERS, MavlinkVehicle, VehicleConfig

KEY = bytes(range(32))
WRONG_KEY = bytes(range(100, 132))
GCS_SYS, GCS_COMP = 255, 190
PARAM_NAMES = ("RESTORING_SCALE", "DAMPING_SCALE", "ROLL_RATE_SCALE", "BENT_PAYLOAD",
               "ARBITRARY_MOMENT", "VIBRATORY_SCALE", "SR_ATTITUDE", "SR_HIGHRES_IMU",
               "SR_SYSTEM_TIME", "NO_SUCH_PARAM", "", "X" * 16)
# Values a PARAM_SET may carry: in range, out of range, and not numbers at all.
PARAM_VALUES = (0.0, 0.5, 1.0, 2.5, 7.0, 999.0, 1e3, 1e4, -1.0, 1e38, float("nan"),
                float("inf"), float("-inf"), 1e-45)
FLOATS = (0.0, 1.0, -1.0, 31.0, 105.0, 1e5, 1e6, -1e6, 1e-45, 3e38, float("nan"),
          float("inf"), float("-inf"))
COMMANDS = (m2.MAV_CMD_SET_MESSAGE_INTERVAL, m2.MAV_CMD_GET_MESSAGE_INTERVAL,
            m2.MAV_CMD_REQUEST_MESSAGE, m2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 65535)
HANG_GUARD_S = 120.0  # a hang guard, not a performance figure (100k frames take ~10 s)
MEMORY_GROWTH_BYTES = 3 * 2**20  # after warm-up; per-frame retention would be far more


FIXED_UNIX_S = 1_765_000_000.0  # the clock of every signer here: no wall clock at all


def fixed_clock() -> float:
    """The vehicle's injected clock (Unix s): a test that runs past a minute must not see
    its signed frames fall outside pymavlink's one-minute timestamp window."""
    return FIXED_UNIX_S


def signing_now() -> int:
    """MAVLink signing timestamp of the fixed clock: 10 us units since 2015-01-01 UTC."""
    return int((fixed_clock() - 1420070400) * 1e5)


class MemoryLink(Link):
    """A link without a socket: `poll` returns what the test queued, `send` keeps the
    last frames (bounded, as a real link's queue is)."""

    def __init__(self) -> None:
        super().__init__()
        self.endpoint = Endpoint("udpin", "127.0.0.1", 0)
        self.inbox: list[tuple[object, bytes]] = []
        self.outbox: deque[bytes] = deque(maxlen=512)

    def send(self, data: bytes) -> bool:
        self.outbox.append(bytes(data))
        self.sent_frames += 1
        return True

    def poll(self) -> list[tuple[object, bytes]]:
        out, self.inbox = self.inbox, []
        return out

    def close(self) -> None:
        pass

    @property
    def state(self) -> str:
        return "memory"


def make_vehicle(signing: bool) -> tuple[MavlinkVehicle, MemoryLink, deque[str]]:
    link = MemoryLink()
    log: deque[str] = deque(maxlen=100)  # bounded: the vehicle logs every refusal
    cfg = VehicleConfig(signing_key=KEY if signing else None)
    v = MavlinkVehicle([link], cfg, dict(SCENARIO), on_param=lambda _k, _v: True,
                       log=log.append, clock=fixed_clock)
    return v, link, log


def state_of(v: MavlinkVehicle) -> tuple[dict, dict]:
    """What a write can change: scenario parameters and stream rates."""
    return dict(v.scenario_values), dict(v.rates)


def same_state(a: tuple[dict, dict], b: tuple[dict, dict]) -> bool:
    # NaN never compares equal, and no state value may be NaN anyway: compare as text.
    return repr(a) == repr(b)


class Encoders:
    """pymavlink encoders for a ground station: v1, v2, v2 signed with the vehicle's key,
    v2 signed with a wrong key (and random link id / system / component, as a forger)."""

    def __init__(self) -> None:
        self.v1 = m1.MAVLink(None, srcSystem=GCS_SYS, srcComponent=GCS_COMP)
        self.v2 = m2.MAVLink(None, srcSystem=GCS_SYS, srcComponent=GCS_COMP)
        self.good = self._signed(KEY, 1)
        self.bad = self._signed(WRONG_KEY, 2)

    @staticmethod
    def _signed(key: bytes, link_id: int):
        e = m2.MAVLink(None, srcSystem=GCS_SYS, srcComponent=GCS_COMP)
        e.signing.secret_key = key
        e.signing.link_id = link_id
        e.signing.timestamp = signing_now()
        e.signing.sign_outgoing = True
        return e


def random_message(rng: np.random.Generator, enc) -> object:
    """One message of a kind the vehicle handles, with random (often hostile) fields."""
    pick = int(rng.integers(0, 8))
    ts, tc = ((1, 1), (0, 0), (1, 0), (2, 1), (1, 7))[int(rng.integers(0, 5))]
    name = PARAM_NAMES[int(rng.integers(0, len(PARAM_NAMES)))].encode()
    if pick <= 1:
        value = PARAM_VALUES[int(rng.integers(0, len(PARAM_VALUES)))]
        return enc.param_set_encode(ts, tc, name, value, m2.MAV_PARAM_TYPE_REAL32)
    if pick == 2:
        index = (-1, 0, 3, 11, 12, 200, 32767)[int(rng.integers(0, 7))]
        return enc.param_request_read_encode(ts, tc, name, index)
    if pick == 3:
        return enc.param_request_list_encode(ts, tc)
    if pick <= 5:
        cmd = COMMANDS[int(rng.integers(0, len(COMMANDS)))]
        params = [FLOATS[int(i)] for i in rng.integers(0, len(FLOATS), 7)]
        if cmd != 0 and rng.random() < 0.6:  # a real message id in param1 half the time
            params[0] = float((30, 31, 105, 116, 2, 0, 107)[int(rng.integers(0, 7))])
        return enc.command_long_encode(ts, tc, cmd, int(rng.integers(0, 256)), *params)
    if pick == 6:
        return enc.request_data_stream_encode(ts, tc, int(rng.integers(0, 256)),
                                              int(rng.integers(0, 65536)),
                                              int(rng.integers(0, 2)))
    kind = (m2.MAV_TYPE_GCS, m2.MAV_TYPE_ROCKET, 0)[int(rng.integers(0, 3))]
    return enc.heartbeat_encode(kind, 8, 0, 0, 4)


def valid_frames(rng: np.random.Generator, n: int, encoders: Callable[[], object]
                 ) -> list[bytes]:
    """`n` frames packed by pymavlink; `encoders()` picks the encoder of each."""
    out = []
    for _ in range(n):
        enc = encoders()
        out.append(bytes(random_message(rng, enc).pack(enc)))
    return out


def mutate(rng: np.random.Generator, corpus: list[bytes]) -> bytes:
    """One fuzz unit: a valid frame, or one damaged in one of several ways."""
    f = bytearray(corpus[int(rng.integers(0, len(corpus)))])
    op = int(rng.integers(0, 9))
    if op == 0:
        return bytes(f)  # intact: keeps the parsers and handlers busy with real work
    if op == 1:  # bit flips
        for _ in range(int(rng.integers(1, 4))):
            i = int(rng.integers(0, len(f)))
            f[i] ^= 1 << int(rng.integers(0, 8))
    elif op == 2:  # truncation
        del f[int(rng.integers(1, len(f))):]
    elif op == 3:  # splice: the head of this frame, the tail of another
        g = corpus[int(rng.integers(0, len(corpus)))]
        f = f[: int(rng.integers(1, len(f)))] + g[int(rng.integers(0, len(g))):]
    elif op == 4:  # the length field lies
        f[1] = int(rng.integers(0, 256))
    elif op == 5:  # random bytes, often behind a MAVLink magic byte
        f = bytearray(rng.bytes(int(rng.integers(1, 300))))
        if rng.random() < 0.7:
            f[0] = (0xFD, 0xFE)[int(rng.integers(0, 2))]
    elif op == 6:  # incompatibility flags set: unknown to the parser
        if f[0] == 0xFD:
            f[2] |= int(rng.integers(2, 256)) & 0xFE
    elif op == 7:  # a byte overwritten anywhere (message id, sysid, payload)
        f[int(rng.integers(0, len(f)))] = int(rng.integers(0, 256))
    else:  # bytes inserted in the middle
        i = int(rng.integers(0, len(f)))
        f[i:i] = rng.bytes(int(rng.integers(1, 20)))
    return bytes(f)


def datagrams(rng: np.random.Generator, corpus: list[bytes], n_units: int,
              n_sources: int) -> Iterator[tuple[object, bytes]]:
    """(source, bytes): 1-6 fuzz units per datagram, from `n_sources` peers (more than
    the vehicle keeps parsers for, so eviction is exercised too)."""
    left = n_units
    while left > 0:
        k = min(left, int(rng.integers(1, 7)))
        left -= k
        src = ("fuzz", int(rng.integers(0, n_sources)))
        yield src, b"".join(mutate(rng, corpus) for _ in range(k))


def answers(link: MemoryLink, name: str) -> list:
    """Messages of type `name` the vehicle sent, parsed by an independent parser."""
    p = m2.MAVLink(None)
    p.robust_parsing = True
    msgs = []
    for frame in link.outbox:
        msgs += [m for m in (p.parse_buffer(frame) or []) if m.get_type() == name]
    return msgs


def request_read(enc, name: str) -> bytes:
    return bytes(enc.param_request_read_encode(1, 1, name.encode(), -1).pack(enc))


def still_answers(v: MavlinkVehicle, link: MemoryLink, source: object) -> bool:
    """After junk from `source` (a parser possibly holding a partial frame), 300 bytes
    of padding and a valid PARAM_REQUEST_READ get a PARAM_VALUE back."""
    link.outbox.clear()
    enc = m2.MAVLink(None, srcSystem=GCS_SYS, srcComponent=GCS_COMP)
    link.inbox.append((source, bytes(300) + request_read(enc, "DAMPING_SCALE")))
    v.service()
    return any(m.param_id == "DAMPING_SCALE" for m in answers(link, "PARAM_VALUE"))


def feed(v: MavlinkVehicle, link: MemoryLink, stream: Iterator[tuple[object, bytes]],
         per_poll: int = 8) -> int:
    """Hand the datagrams to the vehicle `per_poll` at a time; count them."""
    n = 0
    batch: list[tuple[object, bytes]] = []
    for item in stream:
        batch.append(item)
        n += 1
        if len(batch) == per_poll:
            link.inbox, batch = batch, []
            v.service()  # an exception here fails the test: nothing may escape
    link.inbox = batch
    v.service()
    return n


@pytest.mark.slow
def test_fuzz_100k_frames_in_process():
    rng = np.random.default_rng(20261213)
    enc = Encoders()

    # Unsigned vehicle: every kind of frame, valid v1/v2 writes included.
    corpus = valid_frames(rng, 1500, lambda: (enc.v1, enc.v2, enc.good, enc.bad)[
        int(rng.integers(0, 4))])
    v, link, _ = make_vehicle(signing=False)
    # Signed vehicle: no correctly signed write may appear intact in its stream (a splice
    # can carry one whole), so its corpus is unsigned, wrongly signed, and signed reads.
    reads = [f for f in valid_frames(rng, 300, lambda: enc.good)
             if f[7] not in (m2.MAVLINK_MSG_ID_PARAM_SET, m2.MAVLINK_MSG_ID_COMMAND_LONG,
                             m2.MAVLINK_MSG_ID_REQUEST_DATA_STREAM)]
    forged = []
    for _ in range(800):  # valid CRC, garbage signature, a new (link, system, component)
        enc.bad.srcSystem = int(rng.integers(1, 256))
        enc.bad.srcComponent = int(rng.integers(0, 256))
        enc.bad.signing.link_id = int(rng.integers(0, 256))
        forged.append(bytes(random_message(rng, enc.bad).pack(enc.bad)))
    signed_corpus = (valid_frames(rng, 600, lambda: (enc.v1, enc.v2)[int(rng.integers(0, 2))])
                     + reads + forged)
    sv, slink, _ = make_vehicle(signing=True)
    signed_before = state_of(sv)

    n_units = {"unsigned": 70_000, "signed": 30_000}
    warm = 5_000
    # The fuzz units are drawn before tracing starts (the same draws, in the same order, as
    # when they were drawn while feeding): under tracemalloc every allocation of the
    # generator costs several times more, and what is measured is the vehicle's memory.
    # Held in lists allocated untraced, they add nothing to the traced figures.
    sources = MAX_PARSERS + 8
    warm_units = (list(datagrams(rng, corpus, warm, sources)),
                  list(datagrams(rng, signed_corpus, warm, sources)))
    main_units = (list(datagrams(rng, corpus, n_units["unsigned"] - warm, sources)),
                  list(datagrams(rng, signed_corpus, n_units["signed"] - warm, sources)))
    tracemalloc.start()
    try:
        t0 = time.monotonic()
        # Warm-up: every parser slot filled, every dict at its working size.
        feed(v, link, iter(warm_units[0]))
        feed(sv, slink, iter(warm_units[1]))
        base, _ = tracemalloc.get_traced_memory()
        feed(v, link, iter(main_units[0]))
        feed(sv, slink, iter(main_units[1]))
        grown = tracemalloc.get_traced_memory()[0] - base
        elapsed = time.monotonic() - t0
    finally:
        tracemalloc.stop()

    assert sum(n_units.values()) >= 100_000
    assert elapsed < HANG_GUARD_S, f"fuzzing took {elapsed:.0f} s: a hang or a blow-up"
    assert grown < MEMORY_GROWTH_BYTES, f"traced memory grew {grown / 2**20:.1f} MiB"
    assert len(v._parsers) <= MAX_PARSERS and len(sv._parsers) <= MAX_PARSERS
    assert len(v.table.pending) <= len(v.params)
    # The fuzz reached both the error paths and the handlers (else it tested nothing).
    assert v.parse_errors > 1000 and sv.parse_errors > 1000
    # A reachability check, not a statistic: the counts vary between runs (COMMAND_ACK
    # 778-1073 seen, the low one in a clean-clone CI run, when signing timestamps still
    # came from the wall clock; now fixed_clock makes the corpus the same every run).
    assert v.counts.get("PARAM_VALUE", 0) > 1000 and v.counts.get("COMMAND_ACK", 0) > 300
    assert sv.refused > 1000
    # With signing on, nothing unsigned, wrongly signed or damaged changed the vehicle.
    assert same_state(state_of(sv), signed_before)
    # Both still answer, on a fuzzed peer's parser and on a new one.
    for veh, lk in ((v, link), (sv, slink)):
        assert still_answers(veh, lk, ("fuzz", 3))
        assert still_answers(veh, lk, ("fresh", 0))
    # And the signed vehicle still takes a correctly signed write.
    slink.inbox.append((("fresh", 1), bytes(enc.good.param_set_encode(
        1, 1, b"DAMPING_SCALE", 2.5, m2.MAV_PARAM_TYPE_REAL32).pack(enc.good))))
    sv.service()
    assert sv.scenario_values["damping_scale"] == 2.5


def _writes(enc) -> list[tuple[str, bytes]]:
    """Frames that would change the vehicle if they were accepted."""
    return [
        ("param", bytes(enc.param_set_encode(1, 1, b"DAMPING_SCALE", 2.5,
                                             m2.MAV_PARAM_TYPE_REAL32).pack(enc))),
        ("param", bytes(enc.param_set_encode(1, 1, b"SR_ATTITUDE", 7.0,
                                             m2.MAV_PARAM_TYPE_REAL32).pack(enc))),
        ("interval", bytes(enc.command_long_encode(
            1, 1, m2.MAV_CMD_SET_MESSAGE_INTERVAL, 0, m2.MAVLINK_MSG_ID_ATTITUDE, 2e5,
            0, 0, 0, 0, 0).pack(enc))),
        ("stream", bytes(enc.request_data_stream_encode(
            1, 1, m2.MAV_DATA_STREAM_ALL, 3, 1).pack(enc))),
    ]


def _decodes_cleanly(frame: bytes) -> bool:
    """Whether pymavlink's own parser (independent of the vehicle's) accepts the frame's
    CRC and framing: only such frames may change anything."""
    p = m2.MAVLink(None)
    p.robust_parsing = True
    # An unknown message id is returned before the CRC is checked: not a clean decode.
    return any(m.get_type() != "BAD_DATA" and not m.get_type().startswith("UNKNOWN")
               for m in (p.parse_buffer(frame) or []))


def test_frames_with_a_bad_crc_never_change_a_parameter():
    """Every single-bit flip, random 2- and 3-bit flips and bursts of up to 16 bits of
    writes (MAVLink 1 and 2): the X.25 CRC catches each, so none may change a value."""
    rng = np.random.default_rng(7)
    v, link, _ = make_vehicle(signing=False)
    enc = Encoders()
    writes = _writes(enc.v2) + _writes(enc.v1)
    baseline = state_of(v)
    # First: each intact frame does change the vehicle (else the check below is empty).
    for i, (_, frame) in enumerate(writes):
        link.inbox.append((("intact", i), frame))
        v.service()
        assert not same_state(state_of(v), baseline), f"valid write {i} did not apply"
        v.scenario_values.update(SCENARIO)
        v.rates = dict(v.defaults)
    assert same_state(state_of(v), baseline)

    damaged: list[bytes] = []
    for _, frame in writes:
        nbits = 8 * len(frame)
        for b in range(nbits):  # every single-bit error
            f = bytearray(frame)
            f[b // 8] ^= 1 << (b % 8)
            damaged.append(bytes(f))
        for k in (2, 3):  # random multi-bit errors
            for _ in range(300):
                f = bytearray(frame)
                for b in rng.choice(nbits, k, replace=False):
                    f[int(b) // 8] ^= 1 << (int(b) % 8)
                damaged.append(bytes(f))
        for _ in range(300):  # bursts of 2..16 bits
            length = int(rng.integers(2, 17))
            start = int(rng.integers(0, nbits - length))
            pattern = int(rng.integers(0, 1 << (length - 2))) << 1 | 1 | 1 << (length - 1)
            value = int.from_bytes(frame, "little") ^ (pattern << start)
            damaged.append(value.to_bytes(len(frame), "little"))

    checked = 0
    for i, frame in enumerate(damaged):
        if _decodes_cleanly(frame):  # the damage re-framed it into a valid frame: skip
            continue
        link.inbox.append((("damaged", i), frame))  # each from its own fresh parser
        v.service()
        assert same_state(state_of(v), baseline), f"damaged frame {i} applied: {frame.hex()}"
        checked += 1
    assert checked > 0.99 * len(damaged) and checked > 3000
    assert v.parse_errors >= checked * 0.5  # rejected by the parser, not by chance


def _udp_client() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.05)
    return s


def _drain_until(sock: socket.socket, v: MavlinkVehicle, pred, stream: bool,
                 timeout: float = 5.0):
    """Service the vehicle and read the socket until a message matches `pred`."""
    p = m2.MAVLink(None)
    p.robust_parsing = True
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v.service()
        try:
            data = sock.recv(65536)
        except (TimeoutError, BlockingIOError):
            continue
        for m in p.parse_buffer(data) or []:
            if pred(m):
                return m
    raise AssertionError("no answer from the vehicle")


@pytest.mark.parametrize("kind", ["udpin", "tcpin"])
def test_fuzz_through_real_loopback_sockets(kind):
    """A smaller share through the real transports, then a real ground station's request."""
    rng = np.random.default_rng(99 if kind == "udpin" else 100)
    enc = Encoders()
    corpus = valid_frames(rng, 400, lambda: (enc.v1, enc.v2, enc.bad)[int(rng.integers(0, 3))])
    link = UdpInLink(parse_endpoint("udpin:127.0.0.1:0")) if kind == "udpin" else \
        TcpInLink(parse_endpoint("tcpin:127.0.0.1:0"))
    v = MavlinkVehicle([link], VehicleConfig(), dict(SCENARIO), on_param=lambda _k, _v: True)
    if kind == "udpin":
        sock = _udp_client()
    else:
        sock = socket.create_connection(link.address, timeout=5)
        sock.settimeout(0.05)
    def send(data: bytes) -> None:
        if kind == "udpin":
            sock.sendto(data, link.address)
        else:
            sock.sendall(data)

    try:
        t0 = time.monotonic()
        for units, (_, data) in enumerate(datagrams(rng, corpus, 5000, 1), start=1):
            send(data)
            if units % 16 == 0:
                v.service()  # keep the socket buffers from overflowing
                drop_replies(sock)
        v.service()
        assert time.monotonic() - t0 < HANG_GUARD_S
        assert v.parse_errors > 100, "the fuzz did not reach the parser"
        assert link.received_bytes > 100_000
        # A real ground station (pymavlink encoder) is still answered, after padding that
        # flushes whatever partial frame the fuzz left in this peer's parser.
        send(bytes(300))
        send(request_read(m2.MAVLink(None, srcSystem=GCS_SYS, srcComponent=GCS_COMP),
                          "ROLL_RATE_SCALE"))
        m = _drain_until(sock, v, lambda m: m.get_type() == "PARAM_VALUE"
                         and m.param_id == "ROLL_RATE_SCALE", kind == "tcpin")
        # The value in force (the fuzz's intact PARAM_SETs may have changed it), as REAL32.
        assert m.param_value == float(np.float32(v.scenario_values["roll_rate_scale"]))
    finally:
        sock.close()
        link.close()


def drop_replies(sock: socket.socket) -> None:
    """Read and drop what the vehicle sent back (its answers to the fuzz), not waiting."""
    sock.settimeout(0.0)
    try:
        while sock.recv(65536):
            pass
    except (BlockingIOError, TimeoutError):
        pass
    finally:
        sock.settimeout(0.05)


def test_link_queues_are_bounded():
    """A TCP client that never reads gets whole frames dropped, not an ever-growing
    queue; a UDP flood is read at most 256 datagrams per poll; clients are capped."""
    srv = TcpInLink(parse_endpoint("tcpin:127.0.0.1:0"))
    idle = socket.create_connection(srv.address, timeout=5)
    extra = []
    try:
        idle.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        deadline = time.monotonic() + 5
        while not srv.clients and time.monotonic() < deadline:
            srv.poll()
        frame = bytes(1000)
        for _ in range(50_000):  # 50 MB towards a client that reads nothing (more than
            # the kernel's socket buffers take, so the link's own queue must fill)
            srv.send(frame)
        conn = next(iter(srv.clients.values()))
        assert conn.queued <= TCP_QUEUE_BYTES
        assert sum(len(b) for b in conn.out) <= TCP_QUEUE_BYTES
        assert srv.dropped_frames > 0
        for _ in range(MAX_TCP_CLIENTS + 4):
            srv.poll()  # accepts (or refuses) what waits, so the backlog never fills
            extra.append(socket.create_connection(srv.address, timeout=5))
        for _ in range(50):
            srv.poll()
        assert len(srv.clients) <= MAX_TCP_CLIENTS
    finally:
        idle.close()
        for s in extra:
            s.close()
        srv.close()

    udp = UdpInLink(parse_endpoint("udpin:127.0.0.1:0"))
    client = _udp_client()
    try:
        for _ in range(600):
            client.sendto(b"\xfd" + bytes(20), udp.address)
        got = udp.poll()
        assert 0 < len(got) <= 256
    finally:
        client.close()
        udp.close()


def test_tiny_message_interval_cannot_break_the_parameter_list():
    """Found by the fuzz: SET_MESSAGE_INTERVAL with a 1e-45 us interval set a rate of
    7e50 Hz, and the next PARAM_REQUEST_LIST raised OverflowError out of `service()`
    (PARAM_VALUE is REAL32). The rate now stays within the SR_* parameter's range."""
    v, link, _ = make_vehicle(signing=False)
    e = Encoders().v2
    link.inbox = [(("gcs", 0), bytes(e.command_long_encode(
        1, 1, m2.MAV_CMD_SET_MESSAGE_INTERVAL, 0, m2.MAVLINK_MSG_ID_ATTITUDE, 1e-45,
        0, 0, 0, 0, 0).pack(e)) + bytes(e.param_request_list_encode(1, 1).pack(e)))]
    for _ in range(4):  # the list goes out a few values per call
        v.service()
    limit = v.params[v.param_index["SR_ATTITUDE"]].maximum
    assert 0 < v.rates["ATTITUDE"] <= limit
    values = {m.param_id: m.param_value for m in answers(link, "PARAM_VALUE")}
    assert len(values) == len(v.params) and values["SR_ATTITUDE"] == limit


@pytest.mark.slow
def test_forged_signed_frames_cannot_grow_the_signing_state():
    """Found by review of pymavlink's check_signature: it stores a timestamp for every
    (link id, system, component) a signed frame with a good CRC names, before it checks
    the signature. A peer naming new ones in each forged frame (up to 2^24 of them) grew
    the vehicle's memory without bound; the vehicle now keeps a bounded number."""
    rng = np.random.default_rng(5)
    v, link, _ = make_vehicle(signing=True)
    forger = Encoders().bad
    frames = []
    for _ in range(30_000):
        forger.srcSystem = int(rng.integers(1, 256))
        forger.srcComponent = int(rng.integers(0, 256))
        forger.signing.link_id = int(rng.integers(0, 256))
        frames.append(bytes(forger.heartbeat_encode(m2.MAV_TYPE_GCS, 8, 0, 0, 4).pack(forger)))
    tracemalloc.start()
    try:
        for i in range(0, 2000, 20):  # warm-up
            link.inbox = [(("forger", 0), b"".join(frames[i:i + 20]))]
            v.service()
        base = tracemalloc.get_traced_memory()[0]
        for i in range(2000, len(frames), 20):
            link.inbox = [(("forger", 0), b"".join(frames[i:i + 20]))]
            v.service()
        grown = tracemalloc.get_traced_memory()[0] - base
    finally:
        tracemalloc.stop()
    assert grown < 1 * 2**20, f"traced memory grew {grown / 2**20:.1f} MiB"  # ~4 MiB unbounded
    assert still_answers(v, link, ("forger", 0))
