"""The MAVLink vehicle against a ground-station double built on pymavlink alone.

The double (`Gcs`) uses only pymavlink's dialect modules and plain sockets, never our
encoder or parser, so the tests check what a real ground station would see. Every
socket wait has a timeout; everything is on 127.0.0.1 with ephemeral ports.
Rates are checked on the messages' own timestamps (simulated time, exact), and the
wall-clock rate only within wide bounds.
"""

from __future__ import annotations

import itertools
import os
import random
import socket
import threading
import time
from collections.abc import Callable

import pytest
from pymavlink.dialects.v10 import common as m1
from pymavlink.dialects.v20 import common as m2

from sim.scenario import load_scenario
from telemetry.runner import RunConfig, Runner

TIMEOUT = 5.0


class Gcs:
    """A minimal ground station over one transport (UDP or TCP), pymavlink only."""

    def __init__(self, sock: socket.socket, peer: tuple[str, int] | None, stream: bool,
                 key: bytes | None = None, sign: bool = False) -> None:
        self.sock = sock
        self.peer = peer
        self.stream = stream
        self.sock.settimeout(0.05)
        self.mav = m2.MAVLink(None, srcSystem=255, srcComponent=190)
        self.mav.robust_parsing = True
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.link_id = 1
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)
            self.mav.signing.sign_outgoing = sign
            self.mav.signing.allow_unsigned_callback = lambda _m, _id: True
        self.raw: list[bytes] = []
        self.backlog: list = []

    def send_bytes(self, data: bytes) -> None:
        if self.stream:
            self.sock.sendall(data)
        else:
            assert self.peer is not None, "no vehicle address yet"
            self.sock.sendto(data, self.peer)

    def send(self, msg) -> None:
        self.send_bytes(msg.pack(self.mav))

    def _read(self) -> list:
        try:
            if self.stream:
                data = self.sock.recv(65536)
                if not data:
                    raise ConnectionError("vehicle closed the connection")
            else:
                data, addr = self.sock.recvfrom(65536)
                self.peer = self.peer or addr
        except (TimeoutError, BlockingIOError):
            return []
        self.raw.append(data)
        return [m for m in (self.mav.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]

    def collect(self, seconds: float, pred: Callable | None = None) -> list:
        """Every message within `seconds` (those matching `pred` if given)."""
        end = time.monotonic() + seconds
        out = [m for m in self.backlog if pred is None or pred(m)]
        self.backlog = []
        while time.monotonic() < end:
            out += [m for m in self._read() if pred is None or pred(m)]
        return out

    def collect_n(self, n: int, pred: Callable, timeout: float = TIMEOUT) -> list:
        """The next `n` messages matching `pred` (count-based: no wall-clock window;
        `timeout` only bounds a vehicle that stopped sending)."""
        end = time.monotonic() + timeout
        out = [m for m in self.backlog if pred(m)]
        self.backlog = []
        while len(out) < n and time.monotonic() < end:
            out += [m for m in self._read() if pred(m)]
        assert len(out) >= n, f"only {len(out)} of {n} messages before the time-out"
        return out[:n]

    def barrier(self) -> None:
        """Wait until the vehicle has handled everything sent before: a PARAM_VALUE round
        trip (the vehicle answers in order), so what follows is after any change."""
        self.send(self.mav.param_request_read_encode(1, 1, b"", 0))
        self.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and m.param_index == 0)

    def wait_for(self, pred: Callable, timeout: float = TIMEOUT):
        """The first message matching `pred`; later ones stay for the next calls."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msgs = self.backlog or self._read()
            self.backlog = []
            for i, m in enumerate(msgs):
                if pred(m):
                    self.backlog = msgs[i + 1:]
                    return m
        raise AssertionError("timed out waiting for a message")

    def of(self, name: str, timeout: float = TIMEOUT):
        return self.wait_for(lambda m: m.get_type() == name, timeout)

    def command(self, cmd: int, *params: float):
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.mav.command_long_encode(1, 1, cmd, 0, *p))
        return self.wait_for(lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)

    def param_list(self) -> dict[str, float]:
        self.send(self.mav.param_request_list_encode(1, 1))
        got: dict[int, tuple[str, float]] = {}
        count = None
        end = time.monotonic() + TIMEOUT
        pending, self.backlog = self.backlog, []
        # Until every index of the count is in (an event), not in windows of fixed length.
        while time.monotonic() < end and (count is None or len(got) < count):
            msgs, pending = pending or self._read(), []
            for m in msgs:
                if m.get_type() == "PARAM_VALUE":
                    count = m.param_count
                    got[m.param_index] = (m.param_id, m.param_value)
        assert count is not None and len(got) == count, "parameter download incomplete"
        return {name: value for name, value in got.values()}

    def set_param(self, name: str, value: float):
        self.send(self.mav.param_set_encode(1, 1, name.encode(), value,
                                            m2.MAV_PARAM_TYPE_REAL32))
        return self.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name)

    def close(self) -> None:
        self.sock.close()


class Vehicle:
    """A Runner in a thread, stopped (and checked alive) at the end."""

    def __init__(self, **kw) -> None:
        overrides = kw.pop("overrides", {})
        sc = load_scenario("normal").with_overrides({"duration_s": 60.0, **overrides})
        self.runner = Runner(RunConfig(sc, status="off", **kw))
        self.stop = threading.Event()
        self.summary = None
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            self.summary = self.runner.run(self.stop)
        except BaseException as exc:  # surfaced by close()
            self.error = exc

    @property
    def address(self) -> tuple[str, int]:
        return self.runner.links[0].address

    def close(self):
        self.stop.set()
        self.thread.join(10)
        assert not self.thread.is_alive(), "run loop did not stop"
        if self.error:
            raise self.error
        return self.summary


def _udp_sock() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


def connect(kind: str, **kw) -> tuple[Vehicle, Gcs]:
    """Start a vehicle on a `kind` link and a ground station talking to it."""
    key, sign = kw.pop("gcs_key", None), kw.pop("gcs_sign", False)
    if kind == "udpout":
        s = _udp_sock()
        v = Vehicle(mavlink=(f"udpout:127.0.0.1:{s.getsockname()[1]}",), **kw)
        g = Gcs(s, None, False, key, sign)
        g.of("HEARTBEAT")  # learn the vehicle's address from its first datagram
    elif kind == "udpin":
        v = Vehicle(mavlink=("udpin:127.0.0.1:0",), **kw)
        g = Gcs(_udp_sock(), v.address, False, key, sign)
        g.send(g.mav.heartbeat_encode(m2.MAV_TYPE_GCS, m2.MAV_AUTOPILOT_INVALID, 0, 0, 0))
    elif kind == "tcpin":
        v = Vehicle(mavlink=("tcpin:127.0.0.1:0",), **kw)
        s = socket.create_connection(v.address, timeout=TIMEOUT)
        g = Gcs(s, None, True, key, sign)
    elif kind == "tcp":
        srv = socket.socket()
        srv.bind(("127.0.0.1", 0))
        srv.listen(1)
        srv.settimeout(TIMEOUT)
        v = Vehicle(mavlink=(f"tcp:127.0.0.1:{srv.getsockname()[1]}",), **kw)
        s, _ = srv.accept()
        srv.close()
        g = Gcs(s, None, True, key, sign)
    else:
        raise ValueError(kind)
    return v, g


@pytest.fixture
def session(request):
    opened: list[tuple[Vehicle, Gcs]] = []

    def open_(kind: str = "udpout", **kw):
        pair = connect(kind, **kw)
        opened.append(pair)
        return pair

    yield open_
    for v, g in opened:
        g.close()
        v.close()


def spacing_ms(msgs, field: str = "time_boot_ms", scale: float = 1.0) -> set[float]:
    t = [getattr(m, field) * scale for m in msgs]
    return {round(b - a, 3) for a, b in itertools.pairwise(t)}


@pytest.mark.parametrize("kind", ["udpout", "udpin", "tcpin", "tcp"])
@pytest.mark.slow
def test_ground_station_session(session, kind):
    """Heartbeat, full parameter download, a live parameter change, a rate change, acks."""
    _, g = session(kind)
    hb = g.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1)
    assert hb.type == m2.MAV_TYPE_ROCKET
    assert hb.autopilot == m2.MAV_AUTOPILOT_GENERIC
    assert hb.system_status in (m2.MAV_STATE_BOOT, m2.MAV_STATE_ACTIVE)
    if hb.system_status == m2.MAV_STATE_BOOT:  # else the first seen is already the one
        # (heartbeats come at 1 Hz: waiting for a second one cost a second per session)
        hb = g.wait_for(lambda m: m.get_type() == "HEARTBEAT"
                        and m.system_status != m2.MAV_STATE_BOOT)
    assert hb.system_status == m2.MAV_STATE_ACTIVE
    assert b"".join(g.raw)[:1] == b"\xfd"  # MAVLink 2 by default

    params = g.param_list()
    for name in ("RESTORING_SCALE", "DAMPING_SCALE", "ROLL_RATE_SCALE", "BENT_PAYLOAD",
                 "ARBITRARY_MOMENT", "VIBRATORY_SCALE", "SR_ATTITUDE", "SR_HIGHRES_IMU"):
        assert name in params
    assert params["SR_ATTITUDE"] == 50.0 and params["DAMPING_SCALE"] == 1.0

    # A scenario parameter, live: no roll rate from the next sample on.
    assert g.of("ATTITUDE").rollspeed == pytest.approx(27.7, rel=1e-3)
    echo = g.set_param("ROLL_RATE_SCALE", 0.0)
    assert echo.param_value == 0.0
    att = g.of("ATTITUDE")
    assert abs(att.rollspeed) < 1e-9

    # A stream-rate parameter: ATTITUDE every 100 ms of simulated time.
    assert g.set_param("SR_ATTITUDE", 10.0).param_value == 10.0
    g.of("ATTITUDE")
    atts = g.collect_n(4, lambda m: m.get_type() == "ATTITUDE")
    assert spacing_ms(atts) == {100.0}

    # SET_MESSAGE_INTERVAL: HIGHRES_IMU at 20 ms, measured on its timestamps (how the
    # schedule keeps to the wall clock is the pacing benchmark's business).
    ack = g.command(m2.MAV_CMD_SET_MESSAGE_INTERVAL, m2.MAVLINK_MSG_ID_HIGHRES_IMU, 20000)
    assert ack.result == m2.MAV_RESULT_ACCEPTED
    imu = g.collect_n(20, lambda m: m.get_type() == "HIGHRES_IMU")
    assert spacing_ms(imu, "time_usec", 1e-3) == {20.0}
    assert g.param_list()["SR_HIGHRES_IMU"] == pytest.approx(50.0)


@pytest.mark.slow
def test_refused_parameter_keeps_value_and_is_answered(session):
    _, g = session()
    echo = g.set_param("RESTORING_SCALE", -1.0)  # the scenario refuses < 0 (0 is vacuum)
    assert echo.param_value == 1.0
    echo = g.set_param("BENT_PAYLOAD", 0.5)  # a bool takes 0 or 1 only
    assert echo.param_value == 0.0
    assert g.set_param("DAMPING_SCALE", 2.5).param_value == 2.5


def test_param_request_read_by_index_and_name(session):
    _, g = session()
    g.send(g.mav.param_request_read_encode(1, 1, b"DAMPING_SCALE", -1))
    m = g.of("PARAM_VALUE")
    assert m.param_id == "DAMPING_SCALE" and m.param_value == 1.0
    idx = m.param_index
    g.send(g.mav.param_request_read_encode(1, 1, b"", idx))
    m = g.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and m.param_index == idx)
    assert m.param_id == "DAMPING_SCALE"


@pytest.mark.slow
def test_damping_parameter_changes_the_motion():
    """DAMPING_SCALE through MAVLink gives the same motion as the scenario field set offline."""
    from sim.integrate import Stepper
    from sim.model import build_model
    from sim.vehicle import load_vehicle

    sc = load_scenario("normal")
    veh = load_vehicle(sc.vehicle)
    ref = Stepper(build_model(veh, sc.with_overrides({"damping_scale": 5.0})), 1e-3)
    # the runner's retune at sample 0 must give the retuned model's trajectory
    r = Runner(RunConfig(sc.with_overrides({"duration_s": 0.2}), mavlink=(), status="off"))
    assert r._retune("damping_scale", 5.0)
    for _ in range(200):
        a, b = r.stepper.advance(), ref.advance()
    assert float(a.pitch_rate_rad_s) == pytest.approx(float(b.pitch_rate_rad_s), rel=1e-12)
    base = Stepper(build_model(veh, sc), 1e-3)
    for _ in range(200):
        c = base.advance()
    assert abs(float(c.pitch_rate_rad_s) - float(a.pitch_rate_rad_s)) > 1e-4
    r.run()


@pytest.mark.slow
def test_message_interval_disable_restore_and_request_message(session):
    _, g = session()
    hr = m2.MAVLINK_MSG_ID_HIGHRES_IMU
    assert g.command(m2.MAV_CMD_SET_MESSAGE_INTERVAL, hr, -1).result == m2.MAV_RESULT_ACCEPTED
    # After the ACK: 15 ATTITUDE (0.3 s of the 50 Hz stream) and no HIGHRES_IMU among them.
    after = g.collect_n(15, lambda m: m.get_type() in ("ATTITUDE", "HIGHRES_IMU"))
    assert [m for m in after if m.get_type() == "HIGHRES_IMU"] == []
    assert g.command(m2.MAV_CMD_SET_MESSAGE_INTERVAL, hr, 0).result == m2.MAV_RESULT_ACCEPTED
    imu = g.collect_n(10, lambda m: m.get_type() == "HIGHRES_IMU")
    assert spacing_ms(imu, "time_usec", 1e-3) == {10.0}  # the 100 Hz default
    # REQUEST_MESSAGE of a disabled stream: exactly one arrives after the ack
    att = m2.MAVLINK_MSG_ID_ATTITUDE
    g.command(m2.MAV_CMD_SET_MESSAGE_INTERVAL, att, -1)
    g.barrier()
    ack = g.command(m2.MAV_CMD_REQUEST_MESSAGE, att)
    assert ack.result == m2.MAV_RESULT_ACCEPTED
    # Within the next 30 HIGHRES_IMU (0.3 s): the one ATTITUDE asked for, no other.
    msgs = g.collect_n(31, lambda m: m.get_type() in ("ATTITUDE", "HIGHRES_IMU"))
    assert sum(m.get_type() == "ATTITUDE" for m in msgs) == 1
    # GET_MESSAGE_INTERVAL answers with MESSAGE_INTERVAL
    g.command(m2.MAV_CMD_GET_MESSAGE_INTERVAL, hr)
    assert g.of("MESSAGE_INTERVAL").interval_us == 10000
    # an unknown command is acknowledged as unsupported, not ignored
    assert g.command(m2.MAV_CMD_NAV_TAKEOFF).result == m2.MAV_RESULT_UNSUPPORTED


@pytest.mark.slow
def test_request_data_stream(session):
    _, g = session()
    g.send(g.mav.request_data_stream_encode(1, 1, m2.MAV_DATA_STREAM_EXTRA1, 5, 1))
    g.barrier()
    atts = g.collect_n(3, lambda m: m.get_type() == "ATTITUDE_QUATERNION")
    assert spacing_ms(atts) == {200.0}
    g.send(g.mav.request_data_stream_encode(1, 1, m2.MAV_DATA_STREAM_EXTRA1, 0, 0))
    g.barrier()
    msgs = g.collect_n(40, lambda m: m.get_type() in ("ATTITUDE", "HIGHRES_IMU"))
    assert [m for m in msgs if m.get_type() == "ATTITUDE"] == []
    assert g.param_list()["SR_ATTITUDE"] == 0.0


@pytest.mark.slow
def test_junk_on_the_wire(session):
    v, g = session("udpin")
    rng = random.Random(1)
    good = g.mav.param_request_read_encode(1, 1, b"DAMPING_SCALE", -1).pack(g.mav)
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    other = m2.MAVLink(None, srcSystem=7, srcComponent=1)
    for _ in range(200):
        g.send_bytes(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))))
    g.send_bytes(good[:7])  # truncated
    g.send_bytes(bytes(bad_crc))
    g.send_bytes(b"\xfd\xff" + os.urandom(40))  # a header that claims 255 bytes
    # a PARAM_SET to another system must not be applied
    g.send_bytes(other.param_set_encode(9, 1, b"DAMPING_SCALE", 7.0, 9).pack(other))
    for _ in range(300):  # a flood of list requests
        g.send(g.mav.param_request_list_encode(1, 1))
    # Bounded: the flood's answers end. Drained by events (until half a second passes
    # with no PARAM_VALUE), not a fixed wait, so a slow or loaded host only takes longer.
    give_up = time.monotonic() + 60.0
    while g.collect(0.5, lambda m: m.get_type() == "PARAM_VALUE"):
        assert time.monotonic() < give_up, "the answers to the flood never end"
    # still alive, still answering, unchanged
    g.send(g.mav.param_request_read_encode(1, 1, b"DAMPING_SCALE", -1))
    m = g.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "DAMPING_SCALE"
                   and m.param_count > 0)
    assert m.param_value == 1.0
    g.collect(1.0)
    assert g.collect(0.3, lambda m: m.get_type() == "PARAM_VALUE") == []
    assert g.of("HEARTBEAT", 2.0).system_status == m2.MAV_STATE_ACTIVE
    assert v.runner.vehicle.parse_errors > 0


def test_a_junk_datagram_does_not_swallow_the_next_one(session):
    """A UDP datagram holds whole frames: a header claiming 255 bytes in one datagram must
    not eat the command in the next (the parser starts afresh at each datagram; a byte
    stream would keep it, so this is about datagram links only)."""
    _, g = session("udpin")
    g.collect(0.2)
    g.send_bytes(b"\xfd\xff\x00\x00\x07\xff\xbe" + bytes(20))  # a v2 header, then little
    g.send(g.mav.param_request_read_encode(1, 1, b"DAMPING_SCALE", -1))
    m = g.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "DAMPING_SCALE")
    assert m.param_value == 1.0


def test_mavlink1_selectable(session):
    _, g = session("udpout", mavlink_version=1)
    g.collect(0.2)
    frames = b"".join(g.raw)
    assert frames[:1] == b"\xfe" and b"\xfd" not in frames[:1]
    p = m1.MAVLink(None)
    assert any(m.get_type() == "ATTITUDE" for m in p.parse_buffer(frames) or [])


@pytest.mark.slow
def test_scaled_imu_clipping_flagged_once(session):
    _, g = session(overrides={"roll_rate_scale": 2.0})  # 55 rad/s > 32.767
    # The run's own events (start, burnout) come first; then the clipping, once.
    txt = g.wait_for(lambda m: m.get_type() == "STATUSTEXT" and "clipped" in m.text)
    assert "clipped" in txt.text
    imu = g.collect_n(12, lambda m: m.get_type() in ("SCALED_IMU", "STATUSTEXT"))
    assert [m for m in imu if m.get_type() == "STATUSTEXT"] == []
    assert {m.xgyro for m in imu} == {32767}


@pytest.mark.slow
def test_heartbeat_status_follows_the_run():
    s = _udp_sock()
    sc = load_scenario("normal").with_overrides({"duration_s": 0.3})
    Runner(RunConfig(sc, mavlink=(f"udpout:127.0.0.1:{s.getsockname()[1]}",),
                     status="off")).run()
    g = Gcs(s, None, False)
    states = [m.system_status for m in g.collect(0.3, lambda m: m.get_type() == "HEARTBEAT")]
    g.close()
    # BOOT from the moment the links are open (before the model is built) until the
    # flight starts, then ACTIVE, and STANDBY at the end; never BOOT again.
    boots = next(i for i, st in enumerate(states) if st != m2.MAV_STATE_BOOT)
    assert boots >= 1 and states[boots] == m2.MAV_STATE_ACTIVE
    assert states[-1] == m2.MAV_STATE_STANDBY and m2.MAV_STATE_BOOT not in states[boots:]


class PtySock:
    """The master side of a pseudo-terminal with the socket calls Gcs uses."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.timeout = 0.05

    def settimeout(self, t: float) -> None:
        self.timeout = t

    def recv(self, n: int) -> bytes:
        import select

        ready, _, _ = select.select([self.fd], [], [], self.timeout)
        if not ready:
            raise TimeoutError
        return os.read(self.fd, n)

    def sendall(self, data: bytes) -> None:
        while data:
            data = data[os.write(self.fd, data):]

    def close(self) -> None:
        os.close(self.fd)


def _serial_session(baud: int, **kw) -> tuple[Vehicle, Gcs, int]:
    master, slave = os.openpty()
    name = os.ttyname(slave)
    v = Vehicle(mavlink=(f"serial:{name}:{baud}",), **kw)
    return v, Gcs(PtySock(master), None, True), slave


@pytest.mark.slow
def test_serial_pty_session_within_bandwidth():
    v, g, slave = _serial_session(921600)
    try:
        assert v.runner.vehicle.bandwidth_notes == []  # the default streams fit
        assert g.of("HEARTBEAT").type == m2.MAV_TYPE_ROCKET
        assert "SR_ATTITUDE" in g.param_list()
        assert g.set_param("DAMPING_SCALE", 2.0).param_value == 2.0
        ack = g.command(m2.MAV_CMD_SET_MESSAGE_INTERVAL, m2.MAVLINK_MSG_ID_ATTITUDE, 40000)
        assert ack.result == m2.MAV_RESULT_ACCEPTED
        g.of("ATTITUDE")
        assert spacing_ms(g.collect_n(6, lambda m: m.get_type() == "ATTITUDE")) == {40.0}
    finally:
        g.close()
        v.close()
        os.close(slave)


@pytest.mark.slow
def test_serial_slow_baud_lowers_rates_and_stays_within_line_rate():
    v, g, slave = _serial_session(19200)  # 1920 B/s: the defaults need several times that
    try:
        notes = v.runner.vehicle.bandwidth_notes
        assert len(notes) == 1 and "lowered" in notes[0]
        veh = v.runner.vehicle
        assert veh.stream_bytes_per_s() <= 0.8 * 1920 + 1
        assert veh.rates["HIGHRES_IMU"] < 100.0 and veh.rates["ATTITUDE"] > 0
        g.of("HEARTBEAT")
        nbytes_before = sum(map(len, g.raw))
        t0 = time.monotonic()
        g.collect(1.5)
        rate = (sum(map(len, g.raw)) - nbytes_before) / (time.monotonic() - t0)
        assert rate <= 1920 * 1.15  # paced to the line, not queued beyond it
        assert g.param_list()["SR_HIGHRES_IMU"] == pytest.approx(veh.rates["HIGHRES_IMU"],
                                                                 rel=1e-5)
    finally:
        g.close()
        v.close()
        os.close(slave)


KEY = bytes(range(32))


@pytest.mark.slow
def test_signing_refuses_unsigned_writes_and_accepts_signed(session):
    _, unsigned = session("udpout", signing_key=KEY, gcs_key=KEY, gcs_sign=False)
    hb = unsigned.of("HEARTBEAT")
    assert hb.get_signed()  # the vehicle signs with the shared key
    # reads are fine unsigned; writes are refused but answered with the value in force
    assert unsigned.param_list()["DAMPING_SCALE"] == 1.0
    assert unsigned.set_param("DAMPING_SCALE", 3.0).param_value == 1.0
    ack = unsigned.command(m2.MAV_CMD_SET_MESSAGE_INTERVAL, m2.MAVLINK_MSG_ID_ATTITUDE, 1e5)
    assert ack.result == m2.MAV_RESULT_DENIED

    _, wrong = session("udpout", signing_key=KEY, gcs_key=b"\x07" * 32, gcs_sign=True)
    wrong.of("HEARTBEAT")
    assert wrong.set_param("DAMPING_SCALE", 3.0).param_value == 1.0

    _, signed = session("udpout", signing_key=KEY, gcs_key=KEY, gcs_sign=True)
    signed.of("HEARTBEAT")
    assert signed.set_param("DAMPING_SCALE", 3.0).param_value == 3.0
    ack = signed.command(m2.MAV_CMD_SET_MESSAGE_INTERVAL, m2.MAVLINK_MSG_ID_ATTITUDE, 1e5)
    assert ack.result == m2.MAV_RESULT_ACCEPTED and ack.get_signed()


@pytest.mark.slow
def test_hil_mode_messages(session):
    _, g = session("udpout", hil=True)
    hb = g.of("HEARTBEAT")
    assert hb.base_mode & m2.MAV_MODE_FLAG_HIL_ENABLED
    msgs = g.collect_n(150, lambda m: m.get_type() in ("HIL_SENSOR", "HIL_STATE_QUATERNION",
                                                        "ATTITUDE"))
    hs = [m for m in msgs if m.get_type() == "HIL_SENSOR"]
    assert hs and all(m.fields_updated & 0x3F == 0x3F for m in hs)
    # bit 31 (reset) only ever on the very first HIL_SENSOR of the run
    assert not any(m.fields_updated & (1 << 31) for m in hs[1:])
    assert spacing_ms(hs, "time_usec", 1e-3) == {4.0}  # 250 Hz default
    assert hs[0].xgyro == pytest.approx(27.7, rel=1e-6)
    hq = [m for m in msgs if m.get_type() == "HIL_STATE_QUATERNION"]
    att = {m.time_boot_ms: m for m in msgs if m.get_type() == "ATTITUDE"}
    both = [q for q in hq if q.time_usec // 1000 in att]
    assert both
    from telemetry.attitude import euler_to_quaternion

    q = both[0]
    a = att[q.time_usec // 1000]
    assert q.attitude_quaternion == pytest.approx(
        list(euler_to_quaternion(a.roll, a.pitch, a.yaw)), abs=1e-6)
    assert sum(c * c for c in q.attitude_quaternion) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.slow
def test_hil_first_sensor_message_has_reset_bit():
    s = _udp_sock()
    sc = load_scenario("normal").with_overrides({"duration_s": 0.05})
    Runner(RunConfig(sc, hil=True, speed=None, status="off",
                     mavlink=(f"udpout:127.0.0.1:{s.getsockname()[1]}",))).run()
    g = Gcs(s, None, False)
    hs = g.collect(0.3, lambda m: m.get_type() == "HIL_SENSOR")
    g.close()
    assert hs[0].fields_updated == 0x3F | (1 << 31)
    assert all(m.fields_updated == 0x3F for m in hs[1:]) and len(hs) > 5


@pytest.mark.slow
def test_no_hil_messages_without_hil(session):
    _, g = session()
    msgs = g.collect_n(30, lambda m: m.get_type().startswith("HIL_")
                       or m.get_type() == "HIGHRES_IMU")
    assert [m for m in msgs if m.get_type().startswith("HIL_")] == []
    assert g.param_list()["SR_HIL_SENSOR"] == 0.0
