"""The common base of the byte transports: link URLs, the `Link` interface, local addresses.

No MAVLink here: the links carry bytes. One module per transport beside this one.
"""

from __future__ import annotations

import ipaddress
import socket
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

LINK_KINDS = ("udpout", "udpin", "tcpin", "tcp", "serial")
DEFAULT_MAVLINK = "udpout:127.0.0.1:14550"  # where ground stations listen by convention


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


def _libc_sends() -> tuple[Any, Any, Callable[[], int]]:
    """(libc's send(2) and sendto(2) called with the GIL held (ctypes.PyDLL), the errno
    they left); the first two None where there are no such calls (not a POSIX libc).

    socket.send releases the GIL around the system call, as every blocking call must.
    A non-blocking datagram send never waits, but the release still hands the GIL to any
    thread waiting for it (a live viewer's, the recorder's sender when unpaced): the run
    loop then waits to get it back and resumes cold, which cost 2-3x the whole send
    path's CPU per sample (benchmarks/bench_send_path.py). Holding the GIL over a send
    that cannot block costs the other threads a microsecond. The links use them on
    non-blocking sockets only (they must never wait).
    """
    if sys.platform not in ("linux", "darwin") and not sys.platform.startswith("freebsd"):
        return None, None, lambda: 0
    try:
        import ctypes

        libc = ctypes.PyDLL(None, use_errno=True)
        send, sendto = libc.send, libc.sendto
    except (ImportError, OSError, AttributeError, TypeError):
        return None, None, lambda: 0
    send.argtypes = (ctypes.c_int, ctypes.c_char_p, ctypes.c_size_t, ctypes.c_int)
    sendto.argtypes = (ctypes.c_int, ctypes.c_char_p, ctypes.c_size_t, ctypes.c_int,
                       ctypes.c_char_p, ctypes.c_uint32)
    send.restype = sendto.restype = ctypes.c_ssize_t
    return send, sendto, ctypes.get_errno


# LIBC_SEND(fd, data, len(data), flags) and LIBC_SENDTO(fd, data, len(data), flags,
# sockaddr, len(sockaddr)) -> bytes sent or -1 (then libc_errno()), on a non-blocking
# socket and bytes only; None: use the socket's own methods.
LIBC_SEND, LIBC_SENDTO, libc_errno = _libc_sends()


def sockaddr_in(addr: tuple[str, int]) -> bytes | None:
    """The C `struct sockaddr_in` of an IPv4 (host, port) for LIBC_SENDTO, as this
    platform lays it out; None where that is not known (then: socket.sendto)."""
    try:
        ip = socket.inet_aton(addr[0])
    except (OSError, TypeError, IndexError):
        return None
    if sys.platform == "linux":
        family = socket.AF_INET.to_bytes(2, sys.byteorder)  # sa_family_t, host order
    elif sys.platform == "darwin" or sys.platform.startswith("freebsd"):
        family = bytes((16, socket.AF_INET))  # sin_len, then a one-byte family
    else:
        return None
    return family + int(addr[1]).to_bytes(2, "big") + ip + bytes(8)


class Link:
    """Base class: a byte transport. Sources identify peers so that parsers stay separate."""

    endpoint: Endpoint
    bytes_per_s: float | None = None  # bandwidth limit, None for network links

    def __init__(self) -> None:
        self.sent_frames = 0
        self.dropped_frames = 0  # every frame not sent, for whatever reason
        self.refused_frames = 0  # of which the OS refused (full buffer, port unreachable)
        self.received_bytes = 0

    def send(self, data: bytes) -> bool:
        """Queue one frame; False when it was dropped (link full or no peer yet)."""
        raise NotImplementedError

    # Whether each item poll() returns is one whole datagram (UDP): a MAVLink frame never
    # spans two, so the vehicle parses each on its own (a junk header claiming 255 bytes
    # must not swallow the next datagram's command). False: a byte stream (TCP, serial).
    datagrams = False

    def poll(self) -> list[tuple[object, bytes]]:
        """(source, bytes) received since the last call; never blocks."""
        raise NotImplementedError

    def can_send(self, nbytes: int) -> bool:
        """Whether a frame of `nbytes` would go out now (bandwidth-limited links)."""
        return True

    def wake_fds(self) -> list[int] | None:
        """File descriptors whose readability is all `poll()` waits for: while none is
        readable, poll() would find nothing, so the run loop need not call it (it watches
        them during its sleep instead). None: poll at every sample (a link with work of
        its own: a reconnect to try, queued output, a device without a descriptor)."""
        return None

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
