"""Ground stations see a real vehicle (issue 12).

MAVProxy itself (the `mavproxy` package of the test extra) is the ground station of the
first tests: it must detect the vehicle as a rocket, fetch every parameter over MAVFTP
at once (before, it waited for two FTP time-outs), and its `link` command must report
the loss that is really on the wire (0 on loopback; the injected rate with --faults loss=0.1). A
pymavlink station checks the rest: consecutive sequence numbers on every link, the
receiver's gaps equal to the losses /link/faults recorded, and the answers a station
gets on connect (AUTOPILOT_VERSION, PROTOCOL_VERSION, MISSION_COUNT, TIMESYNC, ACKs
for unknown commands, the MAVFTP parameter file and NAKs), and SYS_STATUS health
during a sensor fault.

Synchronisation is by events and counts (a line MAVProxy prints, a number of frames);
time-outs only bound a process that hangs.
"""

from __future__ import annotations

import itertools
import math
import queue
import re
import shutil
import socket
import struct
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path

import pytest
from helpers.vehicle import SCENARIO
from pymavlink.dialects.v20 import common as m2

from sim.scenario import load_scenario
from sim.sensor_faults import SensorFault
from telemetry.faults import parse_fault_option
from telemetry.links import Link
from telemetry.mavlink_frames import imu_trace_frames, resequence
from telemetry.mavlink_requests import (
    CAPABILITIES_V2,
    PROTOCOL_VERSION_CRC_EXTRA,
    flight_sw_version,
    package_version,
    vehicle_uid,
)
from telemetry.mavlink_vehicle import MavlinkVehicle, VehicleConfig
from telemetry.mcap_reader import read_messages
from telemetry.playback import Frame, resequence_frames, vehicle_frames
from telemetry.runner import RunConfig, Runner

MAVPROXY = shutil.which("mavproxy.py") or str(Path(sys.executable).with_name("mavproxy.py"))
TIMEOUT_S = 30.0  # bounds a hung process only


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ----- MAVProxy as the ground station ---------------------------------------------------


class MavProxy:
    """MAVProxy on udpin:127.0.0.1:PORT, driven through its stdin, its output a queue."""

    def __init__(self, port: int) -> None:
        if not Path(MAVPROXY).exists():
            pytest.skip("mavproxy.py not installed (pip install -e '.[test]')")
        self.t0 = time.monotonic()
        self.proc = subprocess.Popen(
            [MAVPROXY, f"--master=udpin:127.0.0.1:{port}", "--no-state", "--streamrate=-1"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            bufsize=1)
        self.lines: queue.Queue[tuple[float, str]] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put((time.monotonic(), line.rstrip()))

    def send(self, command: str) -> float:
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return time.monotonic()

    def expect(self, pattern: str, timeout: float = TIMEOUT_S) -> tuple[float, re.Match]:
        """The first line matching `pattern` from now on: (time it came, match)."""
        end = time.monotonic() + timeout
        rx = re.compile(pattern)
        while time.monotonic() < end:
            try:
                t, line = self.lines.get(timeout=0.2)
            except queue.Empty:
                continue
            self.seen.append(line)
            m = rx.search(line)
            if m:
                return t, m
        raise AssertionError(f"MAVProxy never printed {pattern!r}; it printed: "
                             + " | ".join(self.seen[-30:]))

    def close(self) -> None:
        # Killed, not terminated: MAVProxy catches SIGTERM and then waits in its input
        # loop, so a terminate always cost the whole 5 s wait before the kill (a ground
        # station run with --no-state has nothing to save).
        self.proc.kill()
        self.proc.wait(TIMEOUT_S)
        if self.proc.stdin is not None:
            self.proc.stdin.close()


def _run_in_thread(config: RunConfig) -> tuple[Runner, threading.Event, threading.Thread]:
    runner = Runner(config)
    stop = threading.Event()
    th = threading.Thread(target=runner.run, args=(stop,), daemon=True)
    th.start()
    return runner, stop, th


def _mavproxy_session(faults: str | None):
    port = _free_udp_port()
    sc = load_scenario("normal").with_overrides({"duration_s": 120.0})
    cfg = RunConfig(sc, mavlink=(f"udpout:127.0.0.1:{port}",), mcap=None, status="off",
                    faults=(parse_fault_option(faults),) if faults else ())
    runner, stop, th = _run_in_thread(cfg)
    return runner, stop, th, MavProxy(port)


@pytest.mark.slow
def test_mavproxy_sees_a_rocket_and_fetches_every_parameter_at_once():
    runner, stop, th, mp = _mavproxy_session(None)
    try:
        mp.expect(r"Detected vehicle 1:1")
        n = len(runner.vehicle.params)
        # On connect MAVProxy asks for @PARAM/param.pck over MAVFTP first: served in one
        # burst (before this fix it waited for two FTP time-outs, 11.8 s).
        _, m = mp.expect(r"Received (\d+) parameters \(ftp\)")
        assert int(m.group(1)) == n
        t_req = mp.send("param fetch")
        t_done, m = mp.expect(r"Received (\d+) parameters \(ftp\)")
        assert int(m.group(1)) == n
        # Issue 12's criterion is under 2 s (0.00-0.05 s on a quiet machine; 2.05 s seen
        # with 8 sessions on 2 cores, MAVProxy parsing 1500 frames/s). The bound is
        # generous for load and still catches the regression: without the FTP NAK
        # MAVProxy waited for two FTP time-outs, 11.8 s.
        assert t_done - t_req < 5.0, f"param fetch took {t_done - t_req:.2f} s"
        mp.send("status HEARTBEAT")
        _, m = mp.expect(r"HEARTBEAT \{type : (\d+), autopilot : (\d+)")
        assert int(m.group(1)) == m2.MAV_TYPE_ROCKET
        assert int(m.group(2)) == m2.MAV_AUTOPILOT_GENERIC
        # A clean loopback link: MAVProxy's loss count from the sequence numbers is 0.
        mp.send("link")
        _, m = mp.expect(r"link 1 OK \((\d+) packets.*?(\d+) lost, ([\d.]+)% loss")
        assert int(m.group(1)) > 100
        assert int(m.group(2)) == 0 and float(m.group(3)) == 0.0
    finally:
        mp.close()
        stop.set()
        th.join(TIMEOUT_S)


@pytest.mark.slow
def test_mavproxy_link_reports_the_injected_loss():
    _, stop, th, mp = _mavproxy_session("loss=0.1")
    try:
        mp.expect(r"Detected vehicle 1:1")
        # Count-based: wait until MAVProxy has counted enough frames for a 5-SE band of
        # about +-2.5 percentage points, then read its figure.
        end = time.monotonic() + TIMEOUT_S
        while True:
            mp.send("link")
            _, m = mp.expect(r"link 1 \w+ \((\d+) packets.*?(\d+) lost, ([\d.]+)% loss")
            received, lost = int(m.group(1)), int(m.group(2))
            if received + lost >= 1500 or time.monotonic() > end:
                break
            time.sleep(0.5)  # a polling interval, not a synchronisation: the count decides
        n = received + lost
        p = 0.1
        se = math.sqrt(p * (1 - p) / n)
        measured = lost / n
        assert abs(measured - p) < 5 * se, (measured, p, se, n)
        assert abs(float(m.group(3)) / 100 - measured) < 0.01  # the percentage it prints
    finally:
        mp.close()
        stop.set()
        th.join(TIMEOUT_S)


# ----- a pymavlink station ------------------------------------------------------------


class MemoryLink(Link):
    """A link in memory: frames sent are kept, frames to deliver are queued."""

    def __init__(self) -> None:
        super().__init__()
        self.inbox: deque[tuple[object, bytes]] = deque()
        self.out: list[bytes] = []

    def send(self, data: bytes) -> bool:
        self.out.append(data)
        return True

    def poll(self) -> list[tuple[object, bytes]]:
        got = list(self.inbox)
        self.inbox.clear()
        return got

    def close(self) -> None:
        pass

    @property
    def state(self) -> str:
        return "memory"


GCS = m2.MAVLink(None, srcSystem=255, srcComponent=190)


def _vehicle(nlinks: int = 1, **kw) -> tuple[MavlinkVehicle, list[MemoryLink]]:
    links = [MemoryLink() for _ in range(nlinks)]
    return MavlinkVehicle(links, VehicleConfig(), dict(SCENARIO), clock=lambda: 1.7e9,
                          **kw), links


def _ask(v: MavlinkVehicle, link: MemoryLink, msg) -> list:
    """Deliver `msg` from the station, service the vehicle, decode what came back."""
    link.out.clear()
    link.inbox.append(("gcs", msg.pack(GCS)))
    v.service()
    p = m2.MAVLink(None)
    p.robust_parsing = True
    return [m for f in link.out for m in (p.parse_buffer(f) or [])]


def _seqs(frames: list[bytes]) -> list[int]:
    return [f[4] if f[0] == 0xFD else f[2] for f in frames]


def test_every_frame_on_a_link_takes_the_next_sequence_number_and_replies_stay_on_their_link():
    v, (a, b) = _vehicle(2)
    for _ in range(300):  # more than 256: the number wraps
        v.heartbeat()
    before = list(b.out)
    got = _ask(v, b, GCS.command_long_encode(1, 1, 31999, 0, 0, 0, 0, 0, 0, 0, 0))
    assert [m.get_type() for m in got] == ["COMMAND_ACK"]
    assert len(a.out) == 300  # the answer went to the asking link only
    b.out[:0] = before
    v.heartbeat()
    # Link a: 301 heartbeats numbered 0, 1, ... 255, 0, ... (mod 256).
    assert _seqs(a.out) == [i % 256 for i in range(301)]
    # Link b: its own counter; the ACK took number 300 % 256, the heartbeat after it 301.
    assert _seqs(b.out) == [i % 256 for i in range(302)]
    assert _seqs(a.out)[-1] != _seqs(b.out)[-1]


def test_recorded_trace_frames_are_numbered_consecutively():
    t = [i * 0.01 for i in range(400)]
    frames = imu_trace_frames(t, [[0.1, 0.2, 0.3]] * 400)
    assert _seqs([f for _, f in frames]) == [i % 256 for i in range(len(frames))]
    p = m2.MAVLink(None)
    assert all(m.get_type() != "BAD_DATA" for _, f in frames for m in p.parse_buffer(f) or [])


def test_autopilot_version_answers_both_requests_with_real_capabilities():
    v, (link,) = _vehicle()
    for req in (GCS.command_long_encode(1, 1, m2.MAV_CMD_REQUEST_MESSAGE, 0,
                                        m2.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0),
                GCS.command_long_encode(1, 1, m2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0,
                                        1, 0, 0, 0, 0, 0, 0),
                GCS.command_int_encode(1, 1, 0, m2.MAV_CMD_REQUEST_MESSAGE, 0, 0,
                                       m2.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)):
        ack, av = _ask(v, link, req)
        assert ack.get_type() == "COMMAND_ACK" and ack.result == m2.MAV_RESULT_ACCEPTED
        assert (ack.target_system, ack.target_component) == (255, 190)
        assert av.get_type() == "AUTOPILOT_VERSION"
        caps = av.capabilities
        assert caps & m2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        assert caps & m2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT  # handled: see the request above
        assert caps & m2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
        assert not caps & m2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        assert caps & m2.MAV_PROTOCOL_CAPABILITY_FTP  # the parameter file (see below)
        assert not caps & (m2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                           | m2.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT)
        assert caps == CAPABILITIES_V2
        # The version of the installed package, e.g. 0.1.0 -> 0x000100xx.
        major, minor, patch = (int(x) for x in re.findall(r"\d+", package_version())[:3])
        assert av.flight_sw_version >> 8 == (major << 16) | (minor << 8) | patch
        assert av.flight_sw_version == flight_sw_version(package_version())
        assert av.uid != 0
    # Stable: another vehicle with the same system id has the same uid; another id differs.
    assert vehicle_uid(1) == vehicle_uid(1) != vehicle_uid(2)
    v2, (link2,) = _vehicle()
    _, av2 = _ask(v2, link2, GCS.command_long_encode(
        1, 1, m2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 1, 0, 0, 0, 0, 0, 0))
    assert av2.uid == av.uid


def test_protocol_version_is_a_well_formed_message_300():
    v, (link,) = _vehicle()
    link.inbox.append(("gcs", GCS.command_long_encode(
        1, 1, m2.MAV_CMD_REQUEST_PROTOCOL_VERSION, 0, 1, 0, 0, 0, 0, 0, 0).pack(GCS)))
    v.service()
    frame = link.out[-1]
    assert frame[0] == 0xFD and frame[7] | frame[8] << 8 | frame[9] << 16 == 300
    n = frame[1]
    payload = frame[10:10 + n].ljust(22, b"\0")
    version, lo, hi = struct.unpack_from("<HHH", payload)
    assert (version, lo, hi) == (200, 100, 200)
    # The CRC with message 300's CRC extra (217, from the MAVLink definition).
    crc = m2.x25crc(frame[1:10 + n])
    crc.accumulate(bytes([PROTOCOL_VERSION_CRC_EXTRA]))
    assert struct.unpack_from("<H", frame, 10 + n)[0] == crc.crc


@pytest.mark.parametrize("mission_type", [0, 1, 2, 255])
def test_mission_list_is_empty_for_every_mission_type(mission_type):
    v, (link,) = _vehicle()
    (count,) = _ask(v, link, GCS.mission_request_list_encode(1, 1, mission_type))
    assert count.get_type() == "MISSION_COUNT"
    assert (count.count, count.mission_type) == (0, mission_type)
    assert (count.target_system, count.target_component) == (255, 190)


def test_timesync_requests_are_answered_and_answers_are_not():
    v, (link,) = _vehicle()
    v.t_s = 2.5  # the vehicle's clock: time since boot
    (ts,) = _ask(v, link, GCS.timesync_encode(0, 123456789))
    assert ts.get_type() == "TIMESYNC" and ts.ts1 == 123456789
    assert ts.tc1 == 2_500_000_000
    assert _ask(v, link, GCS.timesync_encode(42, 123456789)) == []  # someone's answer


@pytest.mark.parametrize("command", [0, 176, 400, 31010, 65535])
def test_unknown_commands_are_acked_unsupported(command):
    v, (link,) = _vehicle()
    for msg in (GCS.command_long_encode(1, 1, command, 0, 0, 0, 0, 0, 0, 0, 0),
                GCS.command_int_encode(1, 1, 0, command, 0, 0, 0, 0, 0, 0, 0, 0, 0)):
        (ack,) = _ask(v, link, msg)
        assert ack.get_type() == "COMMAND_ACK" and ack.command == command
        assert ack.result == m2.MAV_RESULT_UNSUPPORTED


def _ftp(opcode: int, seq: int, session: int, path: bytes = b"") -> object:
    hdr = struct.pack("<HBBBBBBI", seq, session, opcode, len(path), 0, 0, 0, 0) + path
    return GCS.file_transfer_protocol_encode(0, 1, 1, list(hdr.ljust(251, b"\0")))


@pytest.mark.parametrize("opcode,path,error", [
    (4, b"/etc/passwd", 10),  # OpenFileRO of anything but the parameter file: FileNotFound
    (3, b"/", 10),  # ListDirectory: FileNotFound
    (5, b"", 4),  # ReadFile without a session: InvalidSession
    (15, b"", 4),  # BurstReadFile without a session: InvalidSession
    (6, b"/x", 7),  # CreateFile (no writes): UnknownCommand
    (99, b"", 7),  # UnknownCommand
])
def test_every_other_ftp_request_gets_a_nak_at_once(opcode, path, error):
    v, (link,) = _vehicle()
    (reply,) = _ask(v, link, _ftp(opcode, 41, 7, path))
    assert reply.get_type() == "FILE_TRANSFER_PROTOCOL"
    assert (reply.target_system, reply.target_component) == (255, 190)
    seq, session, op, size, req_op = struct.unpack_from("<HBBBB", bytes(reply.payload))
    assert (seq, session, op, req_op) == (42, 7, 129, opcode)  # NAK, seq + 1
    assert size == 1 and reply.payload[12] == error


def _ftp_op(reply) -> tuple[int, int, int, int, int, int, bytes]:
    seq, session, op, size, req_op, burst, _, offset = struct.unpack_from(
        "<HBBBBBBI", bytes(reply.payload))
    return seq, session, op, req_op, burst, offset, bytes(reply.payload[12:12 + size])


def _ftp_at(opcode: int, session: int, offset: int, size: int = 239):
    hdr = struct.pack("<HBBBBBBI", 30, session, opcode, size, 0, 0, 0, offset)
    return GCS.file_transfer_protocol_encode(0, 1, 1, list(hdr.ljust(251, b"\0")))


def test_the_parameter_file_downloads_over_ftp_as_mavproxy_decodes_it():
    from MAVProxy.modules.lib.param_ftp import ftp_param_decode  # the client's decoder

    v, (link,) = _vehicle()
    (ack,) = _ask(v, link, _ftp(4, 10, 3, b"@PARAM/param.pck?withdefaults=1"))
    seq, session, op, req_op, _, _, data = _ftp_op(ack)
    assert (seq, session, op, req_op) == (11, 3, 128, 4)
    (size,) = struct.unpack("<I", data)
    blob = b""
    while True:  # burst reads until the end, as MAVProxy does
        ops = [_ftp_op(r) for r in _ask(v, link, _ftp_at(15, 3, len(blob)))]
        if ops[-1][2] == 129:  # past the end: NAK EndOfFile
            assert ops[-1][6] == bytes([6])
            break
        for _, _, op, _, _, off, part in ops:
            assert op == 128 and off == len(blob)
            blob += part
        assert [o[4] for o in ops] == [0] * (len(ops) - 1) + [1]  # burst_complete last
        if len(ops[-1][6]) < 239:  # a short last packet: the end
            break
    assert len(blob) == size
    decoded = ftp_param_decode(blob)
    assert [(n.decode(), t) for n, _, t in decoded.params] == [(p.name, 4) for p in v.params]
    for (_, value, _), p in zip(decoded.params, v.params, strict=True):
        assert value == pytest.approx(v.param_value(p), rel=1e-7)  # float32 of the value
    # Closing the session; a read after it is refused.
    (term,) = _ask(v, link, _ftp(1, 20, 3, b""))
    assert _ftp_op(term)[2] == 128
    (late,) = _ask(v, link, _ftp_at(5, 3, 0))
    assert _ftp_op(late)[2] == 129 and _ftp_op(late)[6] == bytes([4])


def test_ftp_sessions_are_bounded():
    v, (link,) = _vehicle()
    codes = [_ftp_op(_ask(v, link, _ftp(4, i, i, b"@PARAM/param.pck"))[0])[6]
             for i in range(10)]
    assert len(codes[0]) == 4 and codes[:4] == [codes[0]] * 4  # the file size: opened
    assert codes[4:] == [bytes([5])] * 6  # NoSessionsAvailable


def test_sys_status_health_is_cleared_while_a_sensor_fault_window_is_open():
    from sim.instruments import ImuSample  # the IMU readings the vehicle sends

    fault = SensorFault("bias", "gyro.z", 0.3, 0.6, 0.1)  # valid readings, faulty sensor
    v, (link,) = _vehicle(sensor_faults=(fault,))
    v.rates.update({k: 0.0 for k in v.rates})
    v.set_rate("SYS_STATUS", 100.0)
    texts, status = [], []
    rd = ImuSample((0.0, 0.0, 0.1), (0.0, 0.0, 9.8), 0.0)
    p = m2.MAVLink(None)
    for k in range(0, 100):
        t = k * 0.01
        link.out.clear()
        v.on_sample(t, None, rd, _Att())  # type: ignore[arg-type]
        for f in link.out:
            for m in p.parse_buffer(f) or []:
                if m.get_type() == "SYS_STATUS":
                    status.append((t, m))
                elif m.get_type() == "STATUSTEXT":
                    texts.append((t, m.text))
    gyro, accel = m2.MAV_SYS_STATUS_SENSOR_3D_GYRO, m2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    for t, m in status:
        assert m.onboard_control_sensors_present & (gyro | accel) == gyro | accel
        assert m.onboard_control_sensors_enabled & (gyro | accel) == gyro | accel
        inside = 0.3 - 1e-9 <= t < 0.6 - 1e-9
        assert bool(m.onboard_control_sensors_health & gyro) == (not inside), t
        assert m.onboard_control_sensors_health & accel  # the accelerometer is fine
        # Battery "not provided".
        assert (m.voltage_battery, m.current_battery, m.battery_remaining) == (65535, -1, -1)
    assert len(status) == 99  # every sample after the rate was set (t = 0.01 .. 0.99 s)
    assert [(round(t, 2), "on" in x) for t, x in texts] == [(0.3, True), (0.6, False)]


class _Att:
    roll_rad = pitch_rad = yaw_rad = 0.0
    q = (1.0, 0.0, 0.0, 0.0)


# ----- sequence numbers on real links, and the fault bookkeeping ------------------------


def _gaps(seqs: list[int]) -> int:
    return sum((b - a - 1) % 256 for a, b in itertools.pairwise(seqs))


def _vehicle_frames_of(data: bytes) -> list[int]:
    """Sequence numbers of the vehicle's frames (system 1) in a byte stream."""
    p = m2.MAVLink(None)
    p.robust_parsing = True
    return [m.get_seq() for m in p.parse_buffer(data) or []
            if m.get_type() != "BAD_DATA" and m.get_srcSystem() == 1]


@pytest.mark.slow
def test_sequence_numbers_are_continuous_on_udp_and_tcp_links():
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.bind(("127.0.0.1", 0))
    udp.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    tport = _free_udp_port()
    sc = load_scenario("normal").with_overrides({"duration_s": 1.5})
    cfg = RunConfig(sc, mavlink=(f"udpout:127.0.0.1:{udp.getsockname()[1]}",
                                 f"tcpin:127.0.0.1:{tport}"), mcap=None, status="off")
    runner = Runner(cfg)
    tcp = socket.create_connection(("127.0.0.1", tport), timeout=5)
    got = {"udp": [], "tcp": []}
    done = threading.Event()

    def read_udp():
        udp.settimeout(0.2)
        while not done.is_set():
            try:
                got["udp"].append(udp.recv(65536))
            except TimeoutError:
                continue

    def read_tcp():
        tcp.settimeout(0.2)
        while True:
            try:
                data = tcp.recv(65536)
            except TimeoutError:
                if done.is_set():
                    return
                continue
            if not data:
                return
            got["tcp"].append(data)

    threads = [threading.Thread(target=f, daemon=True) for f in (read_udp, read_tcp)]
    for th in threads:
        th.start()
    runner.run()
    done.set()
    for th in threads:
        th.join(10)
    udp_seqs = [s for d in got["udp"] for s in _vehicle_frames_of(d)]
    tcp_seqs = _vehicle_frames_of(b"".join(got["tcp"]))
    for name, seqs, lk in (("udp", udp_seqs, runner.links[0]), ("tcp", tcp_seqs, runner.links[1])):
        assert len(seqs) > 300, name
        assert len(set(seqs)) == 256, name  # the counter runs through every value
        # Every gap is a frame the OS refused (none on loopback with a reader).
        assert _gaps(seqs) == lk.inner.refused_frames, name
    udp.close()
    tcp.close()


@pytest.mark.slow
def test_receiver_gaps_equal_the_losses_recorded_in_link_faults(tmp_path):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    sc = load_scenario("normal").with_overrides({"duration_s": 2.0})
    mcap = tmp_path / "faults.mcap"
    cfg = RunConfig(sc, mavlink=(f"udpout:127.0.0.1:{rx.getsockname()[1]}",), mcap=str(mcap),
                    status="off", speed=None,
                    faults=(parse_fault_option("loss=0.1,burst=0.05:4,outage=0.8-1.0"),))
    runner = Runner(cfg)
    runner.run()
    rx.settimeout(0.5)
    seqs: list[int] = []
    while True:  # everything is in the socket buffer once run() returned
        try:
            seqs += _vehicle_frames_of(rx.recv(65536))
        except TimeoutError:
            break
    rx.close()
    lost = [ev for _, _, ev in read_messages(mcap, topics=["/link/faults"])
            if ev["kind"] in ("loss", "burst", "outage")]
    assert len(lost) > 50
    refused = runner.links[0].inner.refused_frames
    offered = runner.links[0].counts.offered  # frames the vehicle handed to the link
    # Frame i on the link has sequence number i % 256: unwrap what arrived into frame
    # indices (no run of 256 losses in a row here: the longest outage is 0.2 s).
    index = [seqs[0]]
    for a, b in itertools.pairwise(seqs):
        index.append(index[-1] + (b - a - 1) % 256 + 1)
    leading, trailing = index[0], offered - 1 - index[-1]
    # Each lost frame leaves exactly one gap in the numbers the receiver sees (or is
    # before the first / after the last frame that arrived).
    assert leading + _gaps(seqs) + trailing == len(lost) + refused
    # And the frames the fault layer recorded as lost are exactly the missing ones.
    if refused == 0:
        received = set(index)
        missing = [i for i in range(offered) if i not in received]
        assert missing == [ev["frame"] for ev in lost]
        assert [i % 256 for i in missing] == [ev["seq"] for ev in lost]


# ----- burnout play ---------------------------------------------------------------------


def test_play_leaves_out_ground_station_frames_and_resequences():
    veh = m2.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = m2.MAVLink(None, srcSystem=255, srcComponent=190)
    other_gcs = m2.MAVLink(None, srcSystem=42, srcComponent=1)
    frames = []
    for i in range(600):
        frames.append(Frame(i * 0.01, veh.heartbeat_encode(
            m2.MAV_TYPE_ROCKET, m2.MAV_AUTOPILOT_GENERIC, 0, 0, 4).pack(veh)))  # seq stays 0
        if i % 10 == 0:
            frames.append(Frame(i * 0.01, gcs.heartbeat_encode(
                m2.MAV_TYPE_GCS, m2.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(gcs)))
            frames.append(Frame(i * 0.01, other_gcs.heartbeat_encode(
                m2.MAV_TYPE_GCS, m2.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(other_gcs)))
    kept, left_out = vehicle_frames(frames)
    assert left_out == 120 and len(kept) == 600
    assert {f.data[5] for f in kept} == {1}
    renumbered, unknown = resequence_frames(kept)
    assert unknown == 0
    assert _seqs([f.data for f in renumbered]) == [i % 256 for i in range(600)]
    p = m2.MAVLink(None)
    msgs = [m for f in renumbered for m in p.parse_buffer(f.data) or []]
    assert len(msgs) == 600 and all(m.get_type() == "HEARTBEAT" for m in msgs)  # CRCs good
    # The rest of each frame is untouched.
    assert all(a.data[:4] == b.data[:4] and a.data[5:-2] == b.data[5:-2]
               for a, b in zip(kept, renumbered, strict=True))
    assert resequence(b"\xfd\x01", 3) is None  # not a whole frame
