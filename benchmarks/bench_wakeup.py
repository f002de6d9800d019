"""Wake-up lateness of a bare real-time loop beside other tasks, with and without the
short EEVDF slice the emulator's loop asks for (telemetry.scheduler).

    python benchmarks/bench_wakeup.py [--rate 1000] [--seconds 8] [--rounds 3]

The loop is the floor under `burnout run`'s: sleep to each deadline t0 + k / rate (timer
slack 1 ns, as the pacer sets it), then send two UDP datagrams to a loopback socket, and
nothing else. Each round runs it, in turns, beside:

- nothing;
- a burster: a SCHED_BATCH process at nice 5 (the MCAP writer's policy) busy 2.1 ms in
  every 30 ms, as the writer was when it encoded a batch of 32 samples at once;
- the same burster yielding the CPU every 0.1 ms (the writer now: scheduler.Yielder);
- two processes spinning at default priority (a busy bench: one per core here);

each with the thread's default slice and with `WAKEUP_SLICE_NS`. It prints the median
and 99th percentile of the lateness (wake-up past the deadline), and the host's CPU
busy beside the loop and its neighbours (/proc/stat: other sessions show there, not in
a container's process list).
"""

from __future__ import annotations

import argparse
import os
import platform
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.bench_pacing import host_busy_s
from telemetry.scheduler import (
    WAKEUP_SLICE_NS,
    request_slice_ns,
    set_timer_slack_ns,
)

BURSTER = """
import os, sys, time
os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0)); os.nice(5)
piece = float(sys.argv[1]); clock = time.perf_counter
while True:
    t = clock()
    while clock() - t < 2.1e-3:
        s = clock()
        while clock() - s < piece:
            pass
        if piece < 2.1e-3:
            os.sched_yield()
    time.sleep(30e-3 - 2.1e-3)
"""
SPINNER = "while True: pass"
NEIGHBOURS = {
    "nothing": [],
    "burster (2.1 ms every 30 ms)": [["-c", BURSTER, "1"]],
    "burster yielding every 0.1 ms": [["-c", BURSTER, "1e-4"]],
    "two spinning processes": [["-c", SPINNER], ["-c", SPINNER]],
}


def loop(rate_hz: float, seconds: float, short_slice: bool) -> dict:
    """The bare loop in this thread; the lateness's median and p99 (us)."""
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    sink.bind(("127.0.0.1", 0))
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    out.connect(sink.getsockname())
    a, b = bytes(40), bytes(74)
    slack = set_timer_slack_ns(1)
    before = request_slice_ns(WAKEUP_SLICE_NS) if short_slice else None
    n = int(rate_hz * seconds)
    late = []
    try:
        t0 = time.monotonic()
        for k in range(n):
            due = t0 + k / rate_hz
            gap = due - time.monotonic()
            if gap > 0:
                time.sleep(gap)
            late.append(time.monotonic() - due)
            out.send(a)
            out.send(b)
            if k % 64 == 0:
                try:
                    while True:
                        sink.recv(4096, socket.MSG_DONTWAIT)
                except BlockingIOError:
                    pass
    finally:
        if before is not None:
            request_slice_ns(before)
        if slack is not None:
            set_timer_slack_ns(slack)
        out.close()
        sink.close()
    late.sort()
    return {"p50_us": late[n // 2] * 1e6, "p99_us": late[int(n * 0.99)] * 1e6}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=1000.0, help="Hz (1000)")
    ap.add_argument("--seconds", type=float, default=8.0, help="per run (8)")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of every case (3)")
    a = ap.parse_args(argv)
    default_slice = request_slice_ns(WAKEUP_SLICE_NS)
    if default_slice is not None:
        request_slice_ns(default_slice)  # back: the runs set it themselves
    else:
        print("this kernel takes no slice request (Linux before 6.12, or not Linux): "
              "the two columns would be the same")
        return 1
    load = os.getloadavg()
    print(f"# {platform.machine()}, {os.cpu_count()} cores, {platform.release()}; "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; load {load[0]:.2f}; "
          f"{a.rate:g} Hz, {a.seconds:g} s a run, {a.rounds} rounds")
    results: dict[tuple[str, bool], list[dict]] = {}
    for _ in range(a.rounds):
        for name, argvs in NEIGHBOURS.items():
            procs = [subprocess.Popen([sys.executable, *args]) for args in argvs]
            try:
                time.sleep(0.3)
                for short in (False, True):
                    busy0, c0, w0 = host_busy_s(), time.process_time(), time.monotonic()
                    r = loop(a.rate, a.seconds, short)
                    wall = time.monotonic() - w0
                    mine = time.process_time() - c0
                    # Beside the loop and its neighbours (a spinner is a core each).
                    spin = sum(1.0 for args in argvs if args[1] == SPINNER)
                    burst = sum(0.07 for args in argvs if args[1] == BURSTER)
                    other = (host_busy_s() - busy0 - mine) / wall - spin - burst
                    r["others_percent"] = 100.0 * max(0.0, other)
                    results.setdefault((name, short), []).append(r)
            finally:
                for p in procs:
                    p.kill()
                    p.wait()
    print(f"\n| beside | default slice: p50 / p99 us | {WAKEUP_SLICE_NS / 1e6:g} ms slice: "
          "p50 / p99 us | "
          "others' CPU % |\n|---|---|---|---|")
    for name in NEIGHBOURS:
        cells = []
        for short in (False, True):
            runs = results[(name, short)]
            p50 = statistics.median(r["p50_us"] for r in runs)
            p99 = [r["p99_us"] for r in runs]
            cells.append(f"{p50:.0f} / {statistics.median(p99):.0f} "
                         f"[{min(p99):.0f}-{max(p99):.0f}]")
        others = [r["others_percent"] for s in (False, True) for r in results[(name, s)]]
        print(f"| {name} | {cells[0]} | {cells[1]} | {max(others):.0f} max |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
