"""The serial transport: `serial:DEVICE:BAUD` (pyserial), paced to BAUD/10 bytes per second."""

from __future__ import annotations

import contextlib
import os
import time
from typing import Any

from telemetry.links.base import Endpoint, Link

SERIAL_BITS_PER_BYTE = 10  # 8N1: start + 8 data + stop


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
        self.line_bytes_per_s = endpoint.port / SERIAL_BITS_PER_BYTE
        self.bytes_per_s = self.line_bytes_per_s
        self._clock = clock
        self.port: Any = None  # a serial.Serial while the device is open
        self.reopened = 0
        try:
            self._open()
        except Exception as exc:
            raise ValueError(f"cannot open serial device {endpoint.host}: {exc}") from None
        self._budget = self.line_bytes_per_s * self.BURST_S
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
        cap = max(self.line_bytes_per_s * self.BURST_S, 300.0)
        self._budget = min(cap, self._budget + (now - self._last) * self.line_bytes_per_s)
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
            self.refused_frames += 1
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
