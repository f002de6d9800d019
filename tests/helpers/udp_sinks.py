"""Loopback UDP receivers for runs in this process: each drains its datagrams into a list
of its own on a thread while the block runs, with a receive buffer large enough that a
run at 4x real time loses nothing the test did not inject.

    with UdpSinks(2) as sinks:
        Runner(RunConfig(sc, mavlink=sinks.urls, ...)).run()
    sinks.got[0]  # every datagram the first receiver got, in order
"""

from __future__ import annotations

import socket
import threading
import time

SETTLE_S = 0.3  # after the block: the last datagrams still in the kernel's hands


class UdpSinks:
    """`n` UDP sockets bound to 127.0.0.1 (ports chosen by the kernel), drained while open."""

    def __init__(self, n: int, rcvbuf_bytes: int = 8 << 20) -> None:
        self.socks = []
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf_bytes)
            s.bind(("127.0.0.1", 0))
            s.settimeout(0.2)
            self.socks.append(s)
        self.ports = [s.getsockname()[1] for s in self.socks]
        self.urls = tuple(f"udpout:127.0.0.1:{p}" for p in self.ports)
        self.got: list[list[bytes]] = [[] for _ in self.socks]
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._drain, args=(s, g), daemon=True)
                         for s, g in zip(self.socks, self.got, strict=True)]

    def _drain(self, sock: socket.socket, out: list[bytes]) -> None:
        while not self._stop.is_set():
            try:
                out.append(sock.recv(65535))
            except TimeoutError:
                continue
            except OSError:
                return

    def __enter__(self) -> UdpSinks:
        for t in self._threads:
            t.start()
        return self

    def __exit__(self, *exc: object) -> None:
        time.sleep(SETTLE_S)
        self.close()

    def close(self) -> None:
        """Stop draining and close the sockets (also for sinks only bound, never entered)."""
        self._stop.set()
        for t in self._threads:
            if t.ident is not None:
                t.join(2)
        for s in self.socks:
            s.close()
