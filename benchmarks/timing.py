"""Timing shared by the benchmark scripts: medians of repeats (shared, noisy machines),
and the time a spawned `burnout run` takes to put a given message on the wire."""

from __future__ import annotations

import signal
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def timed(fn: Callable[[], T], repeats: int) -> tuple[float, T]:
    """Median wall time (s) of `repeats` calls of `fn`, and the last call's result."""
    times = []
    out = fn()  # the result is also what a caller checks; the warm-up call is not timed
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def cpu_timed(fn: Callable[[], T], repeats: int) -> tuple[float, T]:
    """Median process CPU time (s) of `repeats` calls of `fn` after one untimed warm-up,
    and the last call's result. CPU time: a loaded shared machine slows the wall clock far
    more than it does this process's own work."""
    out = fn()
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        out = fn()
        times.append(time.process_time() - t0)
    return statistics.median(times), out


def is_message(data: bytes, msgid: int) -> bool:
    """Whether a UDP datagram is a MAVLink 1 or 2 frame of message id `msgid` (header only)."""
    if data[:1] == b"\xfd" and len(data) >= 10:
        return data[7] | data[8] << 8 | data[9] << 16 == msgid
    return data[:1] == b"\xfe" and len(data) >= 6 and data[5] == msgid


def first_message_s(run_args: list[str], msgid: int, timeout_s: float,
                    env: dict[str, str] | None = None) -> float:
    """Wall time (s) from spawning `python -m burnout run RUN_ARGS --mavlink
    udpout:127.0.0.1:PORT` (this interpreter, the installed package) to its first frame
    of message id `msgid` at a UDP socket bound to PORT; the process is then stopped with
    SIGINT (which it handles from its first line)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.05)
    port = sock.getsockname()[1]
    cmd = [sys.executable, "-m", "burnout", "run", *run_args,
           "--mavlink", f"udpout:127.0.0.1:{port}"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    try:
        while time.perf_counter() - t0 < timeout_s:
            try:
                data = sock.recv(65536)
            except TimeoutError:
                continue
            if is_message(data, msgid):
                return time.perf_counter() - t0
        raise RuntimeError(f"no message {msgid} from burnout run within {timeout_s} s")
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
        sock.close()
