"""Soak: a long real-time run at 1 kHz with link faults and ground stations that come and go.

    python benchmarks/soak.py [--minutes 30] [--rate 1000] [--out DIR]

The emulator runs in this process (`telemetry.runner.Runner`, as `burnout run` does): the
`normal` scenario (elastic model) stretched to the soak length, ideal sensors, MCAP on,
two MAVLink endpoints:

- udpout with faults (loss 2 %, bursts 2 % of mean length 5, latency 40 ms with 10 ms
  normal jitter, 1 % duplicates, 1 % reordering, bit errors 1e-5);
- tcpin without faults.

A ground-station double in a child process (pymavlink only) reads both. Every minute
it closes its TCP connection and its UDP socket for 5 s and comes back (the UDP port is
rebound, so the vehicle sees "port unreachable" meanwhile).

Reported per minute: resident memory of this process (the emulator; the writer and the
double are other processes), lateness median / p99 / max, frames the double received.
At the end: memory growth after the first minute (target < 10 MB), p99 lateness of the
first against the last minute (target: unchanged), and whether the MCAP file is complete
(one /truth message per sample, one /link/faults message per fault injected).

Lateness is kept per sample in an array (8 bytes per sample, 480 kB per minute at
1 kHz); its size is subtracted from the resident memory reported, so the figure is the
emulator's own growth.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.scenario import load_scenario
from telemetry.faults import parse_fault_option
from telemetry.mcap_reader import read_summary
from telemetry.runner import RunConfig, Runner

FAULTS = "loss=0.02,burst=0.02:5,latency=40ms,jitter=10ms:normal,dup=0.01,reorder=0.01,ber=1e-5"
AWAY_S = 5.0


def rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def ground_station(udp_port: int, tcp_addr: tuple[str, int], minutes: float,
                   counts, stop) -> None:
    """Child process: read both links; every minute go away for AWAY_S and come back."""
    from pymavlink.dialects.v20 import common as m2

    def parser():
        p = m2.MAVLink(None)
        p.robust_parsing = True
        return p

    t0 = time.monotonic()
    cycle = 0
    while not stop.is_set() and time.monotonic() - t0 < minutes * 60 + 30:
        udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        udp.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        udp.bind(("127.0.0.1", udp_port))
        udp.setblocking(False)
        try:
            tcp = socket.create_connection(tcp_addr, timeout=5)
            tcp.setblocking(False)
        except OSError:
            tcp = None
        pu, pt = parser(), parser()
        until = t0 + (cycle + 1) * 60.0
        while time.monotonic() < until and not stop.is_set():
            got = False
            try:
                data = udp.recv(65535)
                n = len([m for m in pu.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"])
                counts[0] += n
                got = True
            except BlockingIOError:
                pass
            if tcp is not None:
                try:
                    data = tcp.recv(65536)
                    if data:
                        counts[1] += len([m for m in pt.parse_buffer(data) or []
                                          if m.get_type() != "BAD_DATA"])
                        got = True
                except BlockingIOError:
                    pass
            if not got:
                time.sleep(0.002)
        udp.close()
        if tcp is not None:
            tcp.close()
        counts[2] += 1  # disconnections
        stop.wait(AWAY_S)
        cycle += 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--out", default=None, help="folder for the MCAP file (default: a temp dir)")
    args = ap.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="soak-"))
    out.mkdir(parents=True, exist_ok=True)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cpus, Python "
          f"{platform.python_version()}; {time.strftime('%Y-%m-%d %H:%M')}")
    duration_s = args.minutes * 60.0
    sc = load_scenario("normal").with_overrides({"duration_s": duration_s,
                                                 "rate_hz": args.rate})
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        udp_port = s.getsockname()[1]
    udp_url = f"udpout:127.0.0.1:{udp_port}"
    path = out / "soak.mcap"
    runner = Runner(RunConfig(
        sc, mavlink=(udp_url, "tcpin:127.0.0.1:0"), mcap=str(path), status="off",
        faults=(parse_fault_option(f"{udp_url}@{FAULTS}"),), record_lateness=True))
    tcp_addr = runner.links[1].address
    ctx = mp.get_context("spawn")
    counts = ctx.Array("q", 3)
    stop = ctx.Event()
    gcs = ctx.Process(target=ground_station,
                      args=(udp_port, tcp_addr, args.minutes, counts, stop), daemon=True)
    gcs.start()
    memory: list[tuple[float, int]] = []
    done = threading.Event()

    queued: list[int] = []  # the recorder's queue (samples waiting for the writer)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_pacing import host_busy_s, proc_cpu_s

    busy: list[tuple[float, float]] = []  # (s since the start, host CPU busy s so far)

    def sample_memory() -> None:
        t0 = time.monotonic()
        while not done.wait(5.0):
            memory.append((time.monotonic() - t0, rss_bytes()))
            busy.append((time.monotonic() - t0, host_busy_s()))
            if runner.recorder is not None:
                queued.append(len(runner.recorder._deque))

    mem_thread = threading.Thread(target=sample_memory, daemon=True)
    mem_thread.start()

    writer = runner.recorder._proc.pid if runner.recorder is not None else None
    writer_cpu0 = proc_cpu_s(writer) if writer is not None else 0.0
    load0 = os.getloadavg()
    t0 = os.times()
    t_start = time.monotonic()
    summary = runner.run()
    wall = time.monotonic() - t_start
    t1 = os.times()
    load1 = os.getloadavg()
    own = t1.user - t0.user + t1.system - t0.system
    child = (t1.children_user - t0.children_user + t1.children_system
             - t0.children_system - writer_cpu0)
    print(f"CPU: emitter {100 * own / wall:.1f} % of a core, MCAP writer "
          f"{100 * child / wall:.1f} % (the ground-station double not counted); pacer "
          f"spin {100 * runner.pacer.spun_s / wall:.1f} %, final margin "
          f"{runner.pacer.margin_s * 1e6:.0f} us; load average at the start "
          f"{load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, at the end "
          f"{load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    done.set()
    stop.set()
    gcs.join(10)
    lat = np.frombuffer(summary.lateness_s, dtype=float) if summary.lateness_s else np.zeros(0)
    per_min = int(60 * args.rate)
    print(f"{summary.samples} samples in {wall:.1f} s wall; {summary.pacer.late} late "
          f"(max {summary.pacer.max_lateness_s * 1e3:.2f} ms)")
    print("minute  RSS(MB)  lateness median / p99 / max (ms)  host CPU busy (% of a core, "
          "all processes: the emulator's share is above)")
    # Memory: the array of lateness grows by 8 bytes per sample (array's over-allocation
    # aside); subtract what it holds at each reading.
    for m in range(max(1, len(lat) // per_min)):  # whole minutes (the last sample alone
        # at the end would make a 32nd "minute" of one sample)
        seg = lat[m * per_min:(m + 1) * per_min] * 1e3
        t_end = (m + 1) * 60.0
        rss = [r for t, r in memory if t <= t_end + 2.5]
        rss_mb = (rss[-1] - min(len(lat), (m + 1) * per_min) * 8) / 1e6 if rss else float("nan")
        span = [(t, b) for t, b in busy if t_end - 60.0 - 2.5 <= t <= t_end + 2.5]
        host = (100.0 * (span[-1][1] - span[0][1]) / (span[-1][0] - span[0][0])
                if len(span) > 1 else float("nan"))
        print(f"{m + 1:6d}  {rss_mb:7.1f}  {np.median(seg):.3f} / {np.percentile(seg, 99):.3f}"
              f" / {seg.max():.2f}  {host:5.0f}")
    if memory:
        adj = [(t, r - min(len(lat), int(t * args.rate)) * 8) for t, r in memory]
        after_first = [r for t, r in adj if t >= 60.0] or [adj[-1][1]]
        growth = (max(after_first) - after_first[0]) / 1e6
        print(f"memory growth after the first minute: {growth:.1f} MB (target < 10 MB); "
              f"the recorder's queue at most {max(queued, default=0)} samples (5 s readings)")
    first = lat[:per_min] * 1e3
    last = lat[-per_min:] * 1e3
    print(f"p99 lateness first minute {np.percentile(first, 99):.3f} ms, last minute "
          f"{np.percentile(last, 99):.3f} ms")
    info = read_summary(path)
    print(f"ground station: {counts[0]} UDP frames, {counts[1]} TCP frames, "
          f"{counts[2]} disconnections")
    print(f"faults injected: {summary.faults}")
    print(f"MCAP: {path} {path.stat().st_size / 1e6:.0f} MB, messages {info['message_count']}, "
          f"per topic {summary.mcap.messages}, dropped {summary.mcap.dropped}, "
          f"error {summary.mcap.error}")
    complete = (summary.mcap.messages.get("/truth") == summary.samples
                and summary.mcap.messages.get("/link/faults") == runner.fault_events
                and summary.mcap.dropped == 0 and summary.mcap.error is None)
    print(f"MCAP complete: {complete} (/truth {summary.mcap.messages.get('/truth')} of "
          f"{summary.samples} samples, /link/faults {summary.mcap.messages.get('/link/faults')}"
          f" of {runner.fault_events} faults)")
    for note in summary.notes:
        print(f"note: {note}")


if __name__ == "__main__":
    main()
