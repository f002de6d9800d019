"""Byte transports for the telemetry links, named by URL.

    udpout:HOST:PORT   send to HOST:PORT; replies to our source port are read
    udpin:HOST:PORT    bind HOST:PORT; answer whoever talks first
    tcpin:HOST:PORT    listen on HOST:PORT; serve several clients at once
    tcp:HOST:PORT      connect to a server (retried once a second until it answers)
    serial:DEV:BAUD    a serial device (pyserial), paced to BAUD/10 bytes per second

Every socket is non-blocking: `send` never waits and `poll` returns what has arrived.
Queues are bounded: a TCP client that does not read, or a serial line that is full,
loses whole frames (counted in `dropped_frames`), never the process's memory. Hosts
default to 127.0.0.1. No MAVLink here: the links carry bytes.
"""

from __future__ import annotations

import contextlib
import errno
import ipaddress
import os
import socket
import time
from collections import deque
from dataclasses import dataclass

LINK_KINDS = ("udpout", "udpin", "tcpin", "tcp", "serial")
TCP_QUEUE_BYTES = 256 * 1024  # per client: about 1 s of the default streams, x10
MAX_TCP_CLIENTS = 8
SERIAL_BITS_PER_BYTE = 10  # 8N1: start + 8 data + stop


@dataclass(frozen=True)
class Endpoint:
    """A parsed link URL. For serial, `host` is the device path and `port` the baud rate."""

    kind: str
    host: str
    port: int

    @property
    def url(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}"


def parse_endpoint(url: str) -> Endpoint:
    """'udpout:127.0.0.1:14550' -> Endpoint. Raises ValueError with a one-line reason."""
    kind, sep, rest = url.partition(":")
    if not sep or kind not in LINK_KINDS:
        raise ValueError(
            f"expected KIND:HOST:PORT with KIND one of {', '.join(LINK_KINDS)}, got {url!r}"
        )
    host, sep, port_text = rest.rpartition(":")
    if not sep:
        raise ValueError(f"expected {kind}:HOST:PORT, got {url!r}")
    try:
        port = int(port_text)
    except ValueError:
        what = "a baud rate" if kind == "serial" else "a port number"
        raise ValueError(f"expected {what} after the last ':', got {url!r}") from None
    if kind == "serial":
        if not host or port <= 0:
            raise ValueError(f"expected serial:DEVICE:BAUD with BAUD > 0, got {url!r}")
    else:
        host = host or "127.0.0.1"
        if not 0 <= port <= 65535 or (port == 0 and kind in ("udpout", "tcp")):
            raise ValueError(f"expected a port in 1..65535, got {url!r}")
    return Endpoint(kind, host, port)


class Link:
    """Base class: a byte transport. Sources identify peers so that parsers stay separate."""

    endpoint: Endpoint
    bytes_per_s: float | None = None  # bandwidth limit, None for network links

    def __init__(self) -> None:
        self.sent_frames = 0
        self.dropped_frames = 0
        self.received_bytes = 0

    def send(self, data: bytes) -> bool:
        """Queue one frame; False when it was dropped (link full or no peer yet)."""
        raise NotImplementedError

    def poll(self) -> list[tuple[object, bytes]]:
        """(source, bytes) received since the last call; never blocks."""
        raise NotImplementedError

    def can_send(self, nbytes: int) -> bool:
        """Whether a frame of `nbytes` would go out now (bandwidth-limited links)."""
        return True

    def close(self) -> None:
        raise NotImplementedError

    @property
    def state(self) -> str:
        """A short human description for the status line."""
        raise NotImplementedError

    @property
    def connected(self) -> bool:
        """True when there is someone to send to."""
        return True


def local_address_for(host: str) -> str:
    """The address to bind to reach `host`: loopback for a loopback host (127.x,
    'localhost', ::1 resolved), else all interfaces (0.0.0.0), since reaching another
    machine is what the user asked for."""
    try:
        infos = socket.getaddrinfo(host, None, socket.AF_INET, socket.SOCK_DGRAM)
    except OSError:
        return "0.0.0.0"
    addrs = {info[4][0] for info in infos}
    return "127.0.0.1" if addrs and all(ipaddress.ip_address(a).is_loopback
                                        for a in addrs) else "0.0.0.0"


def _udp_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setblocking(False)
    return s


class _UdpLink(Link):
    def __init__(self, endpoint: Endpoint) -> None:
        super().__init__()
        self.endpoint = endpoint
        self.sock = _udp_socket()
        self.peer: tuple[str, int] | None = None

    def send(self, data: bytes) -> bool:
        if self.peer is None:
            self.dropped_frames += 1
            return False
        try:
            self.sock.sendto(data, self.peer)
        except (BlockingIOError, ConnectionRefusedError):
            # Full socket buffer, or ICMP port-unreachable from an earlier datagram:
            # nobody listening is not an error for a broadcaster.
            self.dropped_frames += 1
            return False
        except OSError:
            self.dropped_frames += 1
            return False
        self.sent_frames += 1
        return True

    def poll(self) -> list[tuple[object, bytes]]:
        out: list[tuple[object, bytes]] = []
        for _ in range(256):  # bounded work per call, even under a flood
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # ICMP errors surface here on Linux; ignore them
                continue
            if not self.accept_from(addr):
                continue
            self.received_bytes += len(data)
            out.append((addr, data))
        return out

    def accept_from(self, addr: tuple[str, int]) -> bool:
        return True

    def close(self) -> None:
        self.sock.close()


class UdpOutLink(_UdpLink):
    """Send datagrams to a fixed address; read replies arriving at our source port."""

    def __init__(self, endpoint: Endpoint) -> None:
        super().__init__(endpoint)
        self.sock.bind((local_address_for(endpoint.host), 0))
        self.peer = (endpoint.host, endpoint.port)
        # Connected, so that the kernel reports an ICMP "port unreachable" on the next
        # send: frames sent while the ground station is away are counted as dropped.
        with contextlib.suppress(OSError):
            self.sock.connect(self.peer)

    @property
    def state(self) -> str:
        return f"udpout {self.endpoint.host}:{self.endpoint.port}"


class UdpInLink(_UdpLink):
    """Bind an address and answer one peer: the first that sends us anything, until it
    has been silent for PEER_TIMEOUT_S; then the next one that talks takes over (a
    ground station restarted on a new port). Others are ignored meanwhile."""

    PEER_TIMEOUT_S = 5.0

    def __init__(self, endpoint: Endpoint, clock=time.monotonic) -> None:
        super().__init__(endpoint)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind((endpoint.host, endpoint.port))
        self._clock = clock
        self._peer_seen = 0.0
        self.peer_changes = 0

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def accept_from(self, addr: tuple[str, int]) -> bool:
        now = self._clock()
        if self.peer is not None and addr != self.peer:
            if now - self._peer_seen < self.PEER_TIMEOUT_S:
                return False
            self.peer_changes += 1
        self.peer = addr
        self._peer_seen = now
        return True

    @property
    def connected(self) -> bool:
        return self.peer is not None

    @property
    def state(self) -> str:
        host, port = self.address
        who = "waiting" if self.peer is None else f"peer {self.peer[0]}:{self.peer[1]}"
        return f"udpin {host}:{port} {who}"


class _TcpConn:
    """One TCP stream with a bounded outgoing byte queue."""

    def __init__(self, sock: socket.socket, limit: int) -> None:
        sock.setblocking(False)
        with contextlib.suppress(OSError):
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock = sock
        self.limit = limit
        self.out: deque[bytes] = deque()
        self.queued = 0
        self.alive = True

    def queue(self, data: bytes) -> bool:
        if self.queued + len(data) > self.limit:
            return False  # a whole frame dropped: the client is not reading
        self.out.append(data)
        self.queued += len(data)
        self.flush()
        return True

    def flush(self) -> None:
        while self.out and self.alive:
            head = self.out[0]
            try:
                n = self.sock.send(head)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.alive = False
                return
            self.queued -= n
            if n < len(head):
                self.out[0] = head[n:]
                return
            self.out.popleft()

    def read(self) -> bytes | None:
        """Bytes available, b'' if none, None when the peer closed."""
        chunks = []
        for _ in range(64):
            try:
                data = self.sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self.alive = False
                return None
            if not data:
                self.alive = False
                return None if not chunks else b"".join(chunks)
            chunks.append(data)
        return b"".join(chunks)

    def close(self) -> None:
        self.alive = False
        self.sock.close()


class TcpInLink(Link):
    """A TCP server: every connected client gets every frame."""

    def __init__(self, endpoint: Endpoint) -> None:
        super().__init__()
        self.endpoint = endpoint
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.server.bind((endpoint.host, endpoint.port))
        self.server.listen(MAX_TCP_CLIENTS)
        self.server.setblocking(False)
        self.clients: dict[int, _TcpConn] = {}
        self._next_id = 0

    @property
    def address(self) -> tuple[str, int]:
        return self.server.getsockname()

    def _accept(self) -> None:
        while True:
            try:
                sock, _ = self.server.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            if len(self.clients) >= MAX_TCP_CLIENTS:
                sock.close()
                continue
            self._next_id += 1
            self.clients[self._next_id] = _TcpConn(sock, TCP_QUEUE_BYTES)

    def send(self, data: bytes) -> bool:
        ok = bool(self.clients)
        for conn in self.clients.values():
            ok = conn.queue(data) and ok
        if ok:
            self.sent_frames += 1
        else:
            self.dropped_frames += 1
        return ok

    def poll(self) -> list[tuple[object, bytes]]:
        self._accept()
        out: list[tuple[object, bytes]] = []
        for cid, conn in list(self.clients.items()):
            conn.flush()
            data = conn.read()
            if data:
                self.received_bytes += len(data)
                out.append((("tcp", cid), data))
            if not conn.alive:
                conn.close()
                del self.clients[cid]
        return out

    @property
    def connected(self) -> bool:
        return bool(self.clients)

    def close(self) -> None:
        for conn in self.clients.values():
            conn.flush()
            conn.close()
        self.clients.clear()
        self.server.close()

    @property
    def state(self) -> str:
        host, port = self.address
        return f"tcpin {host}:{port} {len(self.clients)} client(s)"


class TcpLink(Link):
    """A TCP client, reconnecting once a second while the server is away."""

    RETRY_S = 1.0

    def __init__(self, endpoint: Endpoint) -> None:
        super().__init__()
        self.endpoint = endpoint
        self.conn: _TcpConn | None = None
        self._connecting: socket.socket | None = None
        self._next_try = 0.0
        self._try_connect()

    def _try_connect(self) -> None:
        now = time.monotonic()
        if self.conn is not None or now < self._next_try:
            return
        if self._connecting is None:
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.setblocking(False)
            err = s.connect_ex((self.endpoint.host, self.endpoint.port))
            if err not in (0, errno.EINPROGRESS, errno.EWOULDBLOCK):
                s.close()
                self._next_try = now + self.RETRY_S
                return
            self._connecting = s
        s = self._connecting
        err = s.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
        if err == 0:
            try:
                s.getpeername()
            except OSError:
                return  # still connecting
            self.conn = _TcpConn(s, TCP_QUEUE_BYTES)
            self._connecting = None
        elif err not in (errno.EINPROGRESS, errno.EALREADY):
            s.close()
            self._connecting = None
            self._next_try = now + self.RETRY_S

    def send(self, data: bytes) -> bool:
        if self.conn is None or not self.conn.queue(data):
            self.dropped_frames += 1
            return False
        self.sent_frames += 1
        return True

    def poll(self) -> list[tuple[object, bytes]]:
        self._try_connect()
        if self.conn is None:
            return []
        self.conn.flush()
        data = self.conn.read()
        if not self.conn.alive:
            self.conn.close()
            self.conn = None
            self._next_try = time.monotonic() + self.RETRY_S
        if data:
            self.received_bytes += len(data)
            return [("tcp", data)]
        return []

    @property
    def connected(self) -> bool:
        return self.conn is not None

    def close(self) -> None:
        if self.conn is not None:
            self.conn.flush()
            self.conn.close()
        if self._connecting is not None:
            self._connecting.close()

    @property
    def state(self) -> str:
        up = "connected" if self.conn else "connecting"
        return f"tcp {self.endpoint.host}:{self.endpoint.port} {up}"


class SerialLink(Link):
    """A serial line at a fixed baud rate, paced by a byte budget (token bucket).

    A frame is written only when the budget allows it, so the OS buffer never holds
    more than a fraction of a second of data; frames beyond the budget are dropped and
    counted. The vehicle lowers its stream rates beforehand so that this is rare.
    When the device goes away (a USB adapter unplugged, a pseudo-terminal closed), the
    port is closed and reopened by path once a second, so a ground station that comes
    back (at the same path, e.g. a socat/udev symlink) gets the streams again.
    """

    BURST_S = 0.05  # budget may accumulate up to 50 ms of line time
    RETRY_S = 1.0

    def __init__(self, endpoint: Endpoint, clock=time.monotonic) -> None:
        super().__init__()
        self.endpoint = endpoint
        self.bytes_per_s = endpoint.port / SERIAL_BITS_PER_BYTE
        self._clock = clock
        self.port = None
        self.reopened = 0
        try:
            self._open()
        except Exception as exc:
            raise ValueError(f"cannot open serial device {endpoint.host}: {exc}") from None
        self._budget = self.bytes_per_s * self.BURST_S
        self._last = clock()
        self._next_try = 0.0

    def _open(self) -> None:
        import serial  # pyserial; imported here so network-only runs do not need it

        self.port = serial.Serial(self.endpoint.host, self.endpoint.port, timeout=0,
                                  write_timeout=0)
        fd = getattr(self.port, "fd", None)
        if fd is not None:
            # pyserial leaves the descriptor blocking: a peer that stops reading would
            # then block the real-time loop in write(). Non-blocking, a full line drops.
            os.set_blocking(fd, False)

    def _lost(self) -> None:
        with contextlib.suppress(Exception):
            self.port.close()
        self.port = None
        self._next_try = self._clock() + self.RETRY_S

    def _reopen(self) -> None:
        if self.port is not None or self._clock() < self._next_try:
            return
        try:
            self._open()
        except Exception:  # still away: try again later
            self.port = None
            self._next_try = self._clock() + self.RETRY_S
            return
        self.reopened += 1

    def _refill(self) -> None:
        now = self._clock()
        cap = max(self.bytes_per_s * self.BURST_S, 300.0)
        self._budget = min(cap, self._budget + (now - self._last) * self.bytes_per_s)
        self._last = now

    def can_send(self, nbytes: int) -> bool:
        self._refill()
        return nbytes <= self._budget

    def send(self, data: bytes) -> bool:
        self._refill()
        if self.port is None or len(data) > self._budget:
            self.dropped_frames += 1
            return False
        try:
            # os.write on the non-blocking descriptor: pyserial's own write retries EAGAIN
            # forever when write_timeout is 0, which hangs on a peer that stopped reading.
            fd = getattr(self.port, "fd", None)
            n = os.write(fd, data) if fd is not None else self.port.write(data)
        except Exception as exc:  # a full buffer (EAGAIN, timeout) or an unplugged device
            n = 0
            if not _is_full(exc):
                self._lost()
        if not n:
            self.dropped_frames += 1
            return False
        self._budget -= len(data)
        self.sent_frames += 1
        return True

    def poll(self) -> list[tuple[object, bytes]]:
        self._reopen()
        if self.port is None:
            return []
        try:
            waiting = self.port.in_waiting
            data = self.port.read(min(waiting, 65536)) if waiting else b""
        except Exception:
            self._lost()
            return []
        if data:
            self.received_bytes += len(data)
            return [("serial", data)]
        return []

    @property
    def connected(self) -> bool:
        return self.port is not None

    def close(self) -> None:
        if self.port is not None:
            with contextlib.suppress(Exception):
                self.port.close()

    @property
    def state(self) -> str:
        up = "" if self.port is not None else " (device lost, reopening)"
        return f"serial {self.endpoint.host} {self.endpoint.port} baud{up}"


def _is_full(exc: Exception) -> bool:
    return isinstance(exc, BlockingIOError) or type(exc).__name__ == "SerialTimeoutException"


def open_link(endpoint: Endpoint) -> Link:
    """Open the transport an endpoint names. Raises ValueError if it cannot."""
    cls = {
        "udpout": UdpOutLink,
        "udpin": UdpInLink,
        "tcpin": TcpInLink,
        "tcp": TcpLink,
        "serial": SerialLink,
    }[endpoint.kind]
    try:
        return cls(endpoint)
    except OSError as exc:
        raise ValueError(f"cannot open {endpoint.url}: {exc.strerror or exc}") from None
