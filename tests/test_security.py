"""Security properties: loopback by default, signing that means something, and no code
execution on any input path.

- Every endpoint kind and the plain UDP sender bind (or connect from) a loopback address
  unless a non-loopback address is written out; checked on the real sockets.
- With a signing key, unsigned, wrongly signed, MAVLink 1 and replayed writes change
  nothing; checked with a ground station on a real loopback socket, built with
  pymavlink's dialect module only. A correctly signed write is the control: it does
  change the vehicle, so the refusals are not an accident of a broken link.
- The packages contain no eval/exec, no pickle or marshal (one audited exception: the
  recorder's private pipe to its own child process), no shell, no unsafe YAML, and every
  np.load says allow_pickle=False. The scanner is tested on a bad sample too.
"""

from __future__ import annotations

import ast
import dataclasses
import socket
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from helpers.vehicle import SCENARIO
from pymavlink.dialects.v10 import common as m1
from pymavlink.dialects.v20 import common as m2

from telemetry import run_config, udp_plain
from telemetry.links import (
    DEFAULT_MAVLINK,
    TcpInLink,
    TcpLink,
    UdpInLink,
    UdpOutLink,
    open_link,
    parse_endpoint,
)
from telemetry.mavlink_vehicle import MavlinkVehicle, VehicleConfig
from telemetry.udp_plain import parse_hostport

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("sim", "telemetry", "replay", "burnout")
KEY = bytes(range(32))
WRONG_KEY = bytes(range(64, 96))
TIMEOUT_S = 5.0


def is_loopback(host: str) -> bool:
    return host.startswith("127.")


def _udp_server() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


# ----- loopback by default ---------------------------------------------------------------


def test_default_endpoints_are_loopback():
    assert is_loopback(parse_endpoint(DEFAULT_MAVLINK).host)
    default = {f.name: f.default for f in dataclasses.fields(run_config.RunConfig)}["mavlink"]
    assert all(is_loopback(parse_endpoint(url).host) for url in default)
    for kind in ("udpout", "udpin", "tcpin", "tcp"):
        assert parse_endpoint(f"{kind}::14550").host == "127.0.0.1"  # host left out
    assert parse_hostport(":9000") == ("127.0.0.1", 9000)


@pytest.mark.parametrize("host", ["", "127.0.0.1"])
def test_listening_links_bind_loopback(host):
    for kind, cls in (("udpin", UdpInLink), ("tcpin", TcpInLink)):
        link = open_link(parse_endpoint(f"{kind}:{host}:0"))
        try:
            assert isinstance(link, cls)
            assert link.address[0] == "127.0.0.1", f"{kind} bound {link.address}"
        finally:
            link.close()


@pytest.mark.parametrize("host", ["", "127.0.0.1", "localhost"])
def test_sending_links_use_loopback(host):
    """udpout's socket (which also reads the replies) and a tcp client's connection."""
    peer = _udp_server()
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    out = UdpOutLink(parse_endpoint(f"udpout:{host}:{peer.getsockname()[1]}"))
    tcp = TcpLink(parse_endpoint(f"tcp:{host}:{srv.getsockname()[1]}"))
    try:
        assert out.sock.getsockname()[0] == "127.0.0.1", out.sock.getsockname()
        end = time.monotonic() + TIMEOUT_S
        while tcp.conn is None and time.monotonic() < end:
            tcp.poll()
            time.sleep(0.01)
        assert tcp.conn is not None, "tcp client did not connect"
        assert tcp.conn.sock.getsockname()[0] == "127.0.0.1"
    finally:
        out.close()
        tcp.close()
        srv.close()
        peer.close()


def test_plain_udp_sender_binds_loopback():
    peer = _udp_server()
    port = peer.getsockname()[1]
    try:
        for target in (f"127.0.0.1:{port}", f":{port}", f"localhost:{port}"):
            sender = udp_plain.UdpSender(target, "binary")
            try:
                assert sender.sock.getsockname()[0] == "127.0.0.1", target
            finally:
                sender.close()
        assert parse_hostport(f":{port}")[0] == "127.0.0.1"
    finally:
        peer.close()


def test_other_addresses_only_when_written_out():
    """All interfaces are bound when, and only when, the URL or target says so (a
    listening address, or a ground station on another machine: TEST-NET 192.0.2.1,
    nothing is sent to it)."""
    for kind in ("udpin", "tcpin"):
        link = open_link(parse_endpoint(f"{kind}:0.0.0.0:0"))
        try:
            assert link.address[0] == "0.0.0.0"
        finally:
            link.close()
    sender = udp_plain.UdpSender("192.0.2.1:9", "binary")
    try:
        assert sender.sock.getsockname()[0] == "0.0.0.0"
    finally:
        sender.close()


# ----- signing: nothing unsigned changes the vehicle --------------------------------------


def signing_now() -> int:
    return int((time.time() - 1420070400) * 1e5)


class Station:
    """A ground station (pymavlink's dialects only) on a loopback UDP socket. Stations
    share the socket: udpin answers the first peer only, as a real one would."""

    def __init__(self, vehicle_addr: tuple[str, int], sock: socket.socket,
                 key: bytes | None = None, timestamp: int | None = None, v1: bool = False,
                 link_id: int = 1) -> None:
        self.sock = sock
        self.sock.settimeout(0.02)
        self.addr = vehicle_addr
        dialect = m1 if v1 else m2
        self.mav = dialect.MAVLink(None, srcSystem=255, srcComponent=190)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.link_id = link_id
            self.mav.signing.timestamp = signing_now() if timestamp is None else timestamp
            self.mav.signing.sign_outgoing = True
        self.parser = m2.MAVLink(None)
        self.parser.robust_parsing = True

    def frame(self, msg) -> bytes:
        return bytes(msg.pack(self.mav))

    def send(self, data: bytes) -> None:
        self.sock.sendto(data, self.addr)

    def writes(self) -> list[tuple[str, bytes]]:
        """One of each write the vehicle handles."""
        e = self.mav
        return [
            ("PARAM_SET", self.frame(e.param_set_encode(1, 1, b"DAMPING_SCALE", 3.0,
                                                        m2.MAV_PARAM_TYPE_REAL32))),
            ("PARAM_SET", self.frame(e.param_set_encode(1, 1, b"SR_HIGHRES_IMU", 5.0,
                                                        m2.MAV_PARAM_TYPE_REAL32))),
            ("COMMAND_LONG", self.frame(e.command_long_encode(
                1, 1, m2.MAV_CMD_SET_MESSAGE_INTERVAL, 0, m2.MAVLINK_MSG_ID_ATTITUDE, 1e5,
                0, 0, 0, 0, 0))),
            ("REQUEST_DATA_STREAM", self.frame(e.request_data_stream_encode(
                1, 1, m2.MAV_DATA_STREAM_ALL, 2, 1))),
        ]

    def receive(self, vehicle: MavlinkVehicle, done: Callable[[list], bool],
                timeout_s: float = 10.0) -> list:
        """Service the vehicle and read its answers until `done(answers so far)` (an
        event: the frame was handled); `timeout_s` only bounds a vehicle that never
        handles it, and the caller's assertion then fails."""
        # What is still queued answers earlier frames (the vehicle runs only in the
        # service() calls below): dropped, so that only this frame's answers count.
        self.sock.setblocking(False)
        try:
            while self.sock.recv(65536):
                pass
        except BlockingIOError:
            pass
        finally:
            self.sock.settimeout(0.02)
        out: list = []
        end = time.monotonic() + timeout_s
        while not done(out) and time.monotonic() < end:
            vehicle.service()
            try:
                data = self.sock.recv(65536)
            except TimeoutError:
                continue
            out += [m for m in (self.parser.parse_buffer(data) or [])
                    if m.get_type() != "BAD_DATA"]
        return out



class SignedVehicle:
    """A signing vehicle on a real udpin link, and the ground-station socket."""

    def __init__(self) -> None:
        self.link = UdpInLink(parse_endpoint("udpin:127.0.0.1:0"))
        self.v = MavlinkVehicle([self.link], VehicleConfig(signing_key=KEY), dict(SCENARIO),
                                on_param=lambda _k, _v: True)
        self.sock = _udp_server()

    def station(self, **kw) -> Station:
        return Station(self.link.address, self.sock, **kw)

    def close(self) -> None:
        self.sock.close()
        self.link.close()


@pytest.fixture
def signed():
    sv = SignedVehicle()
    yield sv
    sv.close()


def state_of(v: MavlinkVehicle) -> str:
    return repr((sorted(v.scenario_values.items()), sorted(v.rates.items())))


# The answer a write gets, accepted or refused: the value in force, or the ack.
_ANSWER = {"PARAM_SET": "PARAM_VALUE", "COMMAND_LONG": "COMMAND_ACK"}


def _refused(v: MavlinkVehicle, station: Station, frames: list[tuple[str, bytes]]) -> None:
    """Every frame is answered (PARAM_VALUE with the value in force, or a DENIED ack)
    and the vehicle is exactly as before."""
    before = state_of(v)
    for name, frame in frames:
        refused = v.refused
        station.send(frame)
        # Handled once the vehicle counted the refusal and sent the answer the frame asks
        # for; anything else it does with the frame comes in the same service() call.
        msgs = station.receive(v, lambda got, name=name, refused=refused: (
            v.refused > refused and (name not in _ANSWER or any(
                m.get_type() == _ANSWER[name] for m in got))))
        assert state_of(v) == before, f"{name} changed the vehicle"
        assert v.refused == refused + 1, f"{name} was not refused (refused={v.refused})"
        if name == "PARAM_SET":
            assert any(m.get_type() == "PARAM_VALUE" for m in msgs)
        if name == "COMMAND_LONG":
            acks = [m for m in msgs if m.get_type() == "COMMAND_ACK"]
            assert acks and acks[0].result == m2.MAV_RESULT_DENIED


def _accepted(v: MavlinkVehicle, station: Station, frames: list[tuple[str, bytes]]) -> None:
    for name, frame in frames:
        before = state_of(v)
        station.send(frame)
        station.receive(v, lambda _got, before=before: state_of(v) != before)
        assert state_of(v) != before, f"signed {name} did not apply"
        v.scenario_values.update(SCENARIO)
        v.rates = dict(v.defaults)


@pytest.mark.slow
def test_signing_refuses_unsigned_wrong_key_and_mavlink1(signed):
    v = signed.v
    # (A wrong key on its own link id: pymavlink records a stream's timestamp before it
    # checks the signature, so on the good station's link id it would lock that out.)
    for station in (signed.station(), signed.station(key=WRONG_KEY, link_id=7),
                    signed.station(v1=True)):
        _refused(v, station, station.writes())
    # Reads stay open unsigned: a ground station may look without being able to touch.
    reader = signed.station()
    reader.send(reader.frame(reader.mav.param_request_read_encode(1, 1, b"DAMPING_SCALE", -1)))
    def damping_value(msgs: list) -> bool:
        return any(m.get_type() == "PARAM_VALUE" and m.param_id == "DAMPING_SCALE"
                   for m in msgs)

    assert damping_value(reader.receive(v, damping_value))
    # The control: the same writes, correctly signed, do change the vehicle.
    good = signed.station(key=KEY)
    _accepted(v, good, good.writes())


@pytest.mark.slow
def test_signing_refuses_a_replay_by_the_same_peer(signed):
    """A signed write seen on the wire cannot be played again: its timestamp is not newer
    than the stream's last."""
    good = signed.station(key=KEY)
    name, frame = good.writes()[0]
    _accepted(signed.v, good, [(name, frame)])
    _refused(signed.v, good, [(name, frame)])  # the same bytes again


@pytest.mark.slow
def test_signing_refuses_an_old_capture_from_a_new_peer(signed):
    """Captured ten minutes ago (a tlog, a sniffer), signed with the right key then, and
    played to a vehicle that has never heard from that peer: more than the minute a new
    stream may lag (pymavlink's rule) behind the vehicle's clock."""
    old = signed.station(key=KEY, timestamp=signing_now() - 10 * 60 * 100_000)
    _refused(signed.v, old, old.writes())
    fresh = signed.station(key=KEY, link_id=2)  # the control: a current stream applies
    _accepted(signed.v, fresh, fresh.writes())


@pytest.mark.slow
def test_signing_refuses_damaged_signatures(signed):
    """Correctly signed frames with one signature or timestamp byte changed."""
    good = signed.station(key=KEY)
    damaged = []
    for i, (name, frame) in enumerate(good.writes()):
        f = bytearray(frame)
        f[-1 - i] ^= 0x40  # a signature byte
        damaged.append((name, bytes(f)))
    f = bytearray(good.writes()[0][1])
    f[-7] ^= 0x01  # the timestamp: the signature no longer matches
    damaged.append(("PARAM_SET", bytes(f)))
    _refused(signed.v, good, damaged)


# ----- no code execution on input ---------------------------------------------------------

# The one audited use of pickle: the recorder ships its own sample tuples to its own
# child process over a private multiprocessing pipe (no file, no socket, no peer input),
# from its sender thread or, in a paced run, from the loop itself (`pump`).
PICKLE_ALLOWED = {("telemetry/mcap_recorder.py", "_send_loop"),
                  ("telemetry/mcap_recorder.py", "pump"),
                  ("telemetry/mcap_recorder.py", "_writer_main")}
UNSAFE_MODULES = {"pickle", "cPickle", "_pickle", "marshal", "shelve", "dill", "cloudpickle",
                  "jsonpickle"}


def _name(node: ast.AST) -> str:
    """'a.b.c' for a Name/Attribute chain, '' otherwise."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
        return ".".join(reversed(parts))
    return ""


def _kw(call: ast.Call, name: str) -> ast.expr | None:
    return next((k.value for k in call.keywords if k.arg == name), None)


def scan(source: str, rel: str) -> list[str]:
    """What in one module could run code from input: eval/exec, pickle-like modules,
    shells, unsafe YAML, np.load without allow_pickle=False."""
    tree = ast.parse(source)
    problems: list[str] = []
    scopes: dict[ast.AST, str] = {}
    for fn in ast.walk(tree):
        if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            for inner in ast.walk(fn):
                scopes.setdefault(inner, fn.name)  # outermost function first (walk order)
    for node in ast.walk(tree):
        where = f"{rel}:{getattr(node, 'lineno', 0)}"
        if isinstance(node, ast.Import | ast.ImportFrom):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""]
            for mod in mods:
                if mod.split(".")[0] in UNSAFE_MODULES and \
                        (rel, scopes.get(node, "")) not in PICKLE_ALLOWED:
                    problems.append(f"{where}: imports {mod}")
        if not isinstance(node, ast.Call):
            continue
        func = _name(node.func)
        last = func.rsplit(".", 1)[-1]
        if func in ("eval", "exec", "builtins.eval", "builtins.exec", "__import__"):
            problems.append(f"{where}: {func}()")
        if func in ("os.system", "os.popen", "subprocess.getoutput",
                    "subprocess.getstatusoutput", "pty.spawn") or (
                        last.startswith("spawn") and func.startswith("os.")):
            problems.append(f"{where}: {func}() runs a shell")
        shell = _kw(node, "shell")
        if shell is not None and not (isinstance(shell, ast.Constant) and shell.value is False):
            problems.append(f"{where}: {func}(shell=...)")
        if func in ("yaml.unsafe_load", "yaml.full_load", "yaml.load_all", "yaml.unsafe_load_all"):
            problems.append(f"{where}: {func}()")
        if func == "yaml.load":
            loader = _kw(node, "Loader") or (node.args[1] if len(node.args) > 1 else None)
            if loader is None or _name(loader).rsplit(".", 1)[-1] not in ("SafeLoader",
                                                                           "CSafeLoader"):
                problems.append(f"{where}: yaml.load without SafeLoader")
        if func in ("np.load", "numpy.load"):
            flag = _kw(node, "allow_pickle")
            if not (isinstance(flag, ast.Constant) and flag.value is False):
                problems.append(f"{where}: np.load without allow_pickle=False")
        if func.endswith(("pickle.loads", "pickle.load")) and \
                (rel, scopes.get(node, "")) not in PICKLE_ALLOWED:
            problems.append(f"{where}: {func}()")
    return problems


def test_scanner_finds_each_kind_of_problem():
    bad = "\n".join([
        "import pickle", "import marshal", "from dill import loads", "import numpy as np",
        "import os, subprocess, yaml",
        "eval('1')", "exec('x = 1')", "os.system('ls')", "subprocess.run('ls', shell=True)",
        "subprocess.Popen(['ls'], shell=flag)", "yaml.load(text)",
        "yaml.load(text, Loader=yaml.Loader)", "yaml.unsafe_load(text)", "np.load('a.npz')",
        "np.load('a.npz', allow_pickle=True)", "__import__('os')",
    ])
    found = scan(bad, "x.py")
    lines = {int(f.split(":")[1]) for f in found}
    assert lines == {1, 2, 3, *range(6, 17)} and len(found) == 14, found
    good = "\n".join([
        "import numpy as np, subprocess, yaml", "np.load('a.npz', allow_pickle=False)",
        "subprocess.run(['ls'], check=False)", "yaml.load(t, Loader=yaml.SafeLoader)",
        "yaml.safe_load(t)", "model.eval()", "json.loads(t)",
    ])
    assert scan(good, "x.py") == [], scan(good, "x.py")


@pytest.mark.slow
def test_no_code_execution_on_any_input_path():
    files = [p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))]
    assert len(files) > 40, "the scan found too few files to mean anything"
    problems = []
    for path in files:
        rel = path.relative_to(ROOT).as_posix()
        problems += scan(path.read_text(encoding="utf-8"), rel)
    assert problems == [], "\n".join(problems)
    # The audited exception is still what it claims to be (the scan is not vacuous there).
    recorder = (ROOT / "telemetry" / "mcap_recorder.py").read_text(encoding="utf-8")
    assert scan(recorder, "telemetry/other.py"), "the allowed pickle use moved or vanished"
