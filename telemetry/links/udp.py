"""UDP transports: `udpout:HOST:PORT` (send to a fixed address, read replies at our
source port) and `udpin:HOST:PORT` (bind, answer whoever talks first)."""

from __future__ import annotations

import contextlib
import errno
import socket
import time

from telemetry.links.base import (
    LIBC_SEND,
    LIBC_SENDTO,
    Endpoint,
    Link,
    libc_errno,
    local_address_for,
    sockaddr_in,
)


def _udp_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setblocking(False)
    return s


class _UdpLink(Link):
    datagrams = True

    def __init__(self, endpoint: Endpoint) -> None:
        super().__init__()
        self.endpoint = endpoint
        self.sock = _udp_socket()
        self.peer: tuple[str, int] | None = None
        # For a send that keeps the GIL (telemetry.links.base.LIBC_SEND, LIBC_SENDTO):
        # the socket's descriptor once there is a peer (-1: socket.sendto), and the
        # peer's sockaddr (None: the socket is connected to it, udpout).
        self._fd = -1
        self._to: bytes | None = None

    def _use_peer(self, peer: tuple[str, int], connected: bool) -> None:
        """Send to `peer` from now on (through libc where it can)."""
        self.peer = peer
        to = None if connected else sockaddr_in(peer)
        usable = LIBC_SEND is not None if connected else (to is not None
                                                         and LIBC_SENDTO is not None)
        self._fd = self.sock.fileno() if usable else -1
        self._to = to

    def send(self, data: bytes) -> bool:
        fd = self._fd
        if fd >= 0 and type(data) is bytes:
            to = self._to
            while (LIBC_SEND(fd, data, len(data), 0) if to is None
                   else LIBC_SENDTO(fd, data, len(data), 0, to, len(to))) < 0:
                if libc_errno() != errno.EINTR:
                    # Full socket buffer, port unreachable (ICMP), ...: as below.
                    self.dropped_frames += 1
                    self.refused_frames += 1
                    return False
                # Interrupted by a signal: sent again, as socket.send does.
            self.sent_frames += 1
            return True
        if self.peer is None:
            self.dropped_frames += 1
            return False
        try:
            self.sock.sendto(data, self.peer)
        except (BlockingIOError, ConnectionRefusedError):
            # Full socket buffer, or ICMP port-unreachable from an earlier datagram:
            # nobody listening is not an error for a broadcaster.
            self.dropped_frames += 1
            self.refused_frames += 1
            return False
        except OSError:
            self.dropped_frames += 1
            self.refused_frames += 1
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

    def wake_fds(self) -> list[int] | None:
        return [self.sock.fileno()]

    def close(self) -> None:
        self._fd = -1  # the number may name another file once closed (then: sendto fails)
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
            self._use_peer(self.peer, connected=True)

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
        if addr != self.peer:
            self._use_peer(addr, connected=False)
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
