"""TCP transports: `tcpin:HOST:PORT` (a server, every client gets every frame) and
`tcp:HOST:PORT` (a client, reconnecting once a second). Outgoing queues are bounded per
connection: a client that does not read loses whole frames, never the process's memory."""

from __future__ import annotations

import contextlib
import errno
import socket
import time
from collections import deque

from telemetry.links.base import LIBC_SEND, Endpoint, Link, libc_errno

TCP_QUEUE_BYTES = 256 * 1024  # per client: about 1 s of the default streams, x10
MAX_TCP_CLIENTS = 8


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
        # For a send that keeps the GIL (telemetry.links.base.LIBC_SEND); -1: socket.send.
        self._fd = sock.fileno() if LIBC_SEND is not None else -1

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
            n = self._send(head)
            if n is None:
                return
            self.queued -= n
            if n < len(head):
                self.out[0] = head[n:]
                return
            self.out.popleft()

    def _send(self, head: bytes) -> int | None:
        """Bytes of `head` the OS took; None when it took none (no room: the queue waits;
        an error: the connection is dead)."""
        fd = self._fd
        if fd >= 0 and type(head) is bytes:
            while True:
                n = LIBC_SEND(fd, head, len(head), 0)
                if n >= 0:
                    return n
                err = libc_errno()
                if err in (errno.EAGAIN, errno.EWOULDBLOCK):
                    return None
                if err != errno.EINTR:  # interrupted by a signal: again, as socket.send
                    self.alive = False
                    return None
        try:
            return self.sock.send(head)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError:
            self.alive = False
            return None

    def read(self) -> bytes | None:
        """Bytes available, b'' if none, None when the peer closed."""
        chunks: list[bytes] = []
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
        self._fd = -1  # the number may name another file once closed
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
            # A client's queue full: the OS took nothing from it for a while.
            self.refused_frames += bool(self.clients)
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

    def wake_fds(self) -> list[int] | None:
        if any(c.out for c in self.clients.values()):
            return None  # output waiting for room: poll() flushes it
        return [self.server.fileno(), *(c.sock.fileno() for c in self.clients.values())]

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
            self.refused_frames += self.conn is not None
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

    def wake_fds(self) -> list[int] | None:
        if self.conn is None or self.conn.out:
            return None  # connecting, or output waiting for room
        return [self.conn.sock.fileno()]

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
