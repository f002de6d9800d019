"""Pacing benchmark: `burnout run`'s real-time loop, a naive loop and dependency-only loops.

    python benchmarks/bench_pacing.py --duration 10            # the issue-17 matrix
    python benchmarks/bench_pacing.py --duration 10 --rate 4000 --imu-only --only paced
    python benchmarks/bench_pacing.py --duration 5 --find-max   # the highest rate held

The paced run is `telemetry.runner.Runner` as `burnout run` uses it: the elastic `normal`
scenario, MAVLink to a loopback UDP socket, an MCAP recording, and ATTITUDE + HIGHRES_IMU
at the sample rate (one of each per sample; `--imu-only`: HIGHRES_IMU only, ATTITUDE at
its default 50 Hz). Per sample it records the lateness (release time minus the deadline
t0 + k / rate). Beside it, in the same run:

- `no-prefetch`: the same loop computing each model chunk at a sample's deadline;
- `naive`: the same stepping and sends, then `time.sleep(1 / rate)` (its lateness is
  measured against the same absolute schedule, so its drift shows);
- `ref-mavlink`: the dependency-only reference for the wire, a loop that only packs the
  same frames with pymavlink (message objects, `msg.pack`) from precomputed values and
  sends them to the socket, unpaced: the cost of pymavlink and the socket alone;
- `ref-mcap`: the dependency-only reference for the recording, the `mcap` library
  writing the same messages (JSON already encoded) to a zstd-chunked file, unpaced;
- `ref-mcap-writer`: the same with the MCAP writer in use (`telemetry.mcap_writer.
  McapWriter`, the `mcap` library's file byte for byte).

CPU is process CPU time (user + system, `os.times`) over wall time, the MCAP writer
process included (its CPU counts as the run's children once it has been joined; what
it used to start, before the run, is read from /proc and left out); the
references report their CPU per sample and what that is as a share of a core at the
rate. Each case runs `--repeats` times; the table gives medians and, in brackets, the
range. The load average (`os.getloadavg`) before and after is printed with it: figures
from a loaded host are loaded figures.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.integrate import Stepper
from sim.model import build_model
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle
from telemetry.attitude import attitude_of
from telemetry.runner import RunConfig, Runner

STALL_S = 5e-3
LATE_S = 2.5e-4


def _scenario(duration_s: float, rate_hz: float, rigid: bool = False):
    return load_scenario("normal").with_overrides(
        {"duration_s": duration_s, "rate_hz": rate_hz, "rigid": rigid})


def _sink() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    s.bind(("127.0.0.1", 0))
    return s


def proc_cpu_s(pid: int) -> float:
    """CPU seconds (user + system) process `pid` has used so far (Linux /proc)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rpartition(")")[2].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def host_busy_s() -> float:
    """CPU seconds every CPU of the host has been busy so far (Linux /proc/stat: all but
    idle and iowait), whatever process used them (other sessions' included, which a
    process list in a container does not show); 0.0 where unreadable. Tick-sampled:
    beside a loop that wakes at 1 kHz it reads tens of % high or low, so a hint of a
    busy neighbour, not a measure."""
    try:
        with open("/proc/stat") as f:
            fields = [int(v) for v in f.readline().split()[1:]]
    except (OSError, ValueError):
        return 0.0
    return (sum(fields[:8]) - fields[3] - fields[4]) / os.sysconf("SC_CLK_TCK")


def _cpu_s(t0: os.times_result, t1: os.times_result) -> tuple[float, float]:
    """(this process, its joined children) CPU seconds between two os.times()."""
    return (t1.user - t0.user + t1.system - t0.system,
            t1.children_user - t0.children_user + t1.children_system - t0.children_system)


def figures(lateness_s: np.ndarray, rate_hz: float, wall_s: float, cpu_s: float,
            child_cpu_s: float = 0.0) -> dict:
    """Statistics of per-sample lateness (s) on a 1/rate schedule."""
    late = np.asarray(lateness_s)
    gaps = np.diff(late) + 1.0 / rate_hz  # time between consecutive releases
    return {
        "samples": int(late.size),
        "median_ms": float(np.median(late) * 1e3),
        "p99_ms": float(np.percentile(late, 99) * 1e3),
        "max_ms": float(late.max() * 1e3),
        "late_count": int(np.sum(late > LATE_S)),
        "end_drift_ms": float(late[-1] * 1e3),
        "stalls_gt_5ms": int(np.sum(gaps > STALL_S)),
        "cpu_percent": 100.0 * (cpu_s + child_cpu_s) / wall_s,
        "writer_cpu_percent": 100.0 * child_cpu_s / wall_s,
        "cpu_us_per_sample": 1e6 * (cpu_s + child_cpu_s) / late.size,
        "wall_s": wall_s,
    }


def _streams(rate_hz: float, imu_only: bool) -> tuple[tuple[str, float], ...]:
    return ((("HIGHRES_IMU", rate_hz),) if imu_only
            else (("ATTITUDE", rate_hz), ("HIGHRES_IMU", rate_hz)))


def paced(duration_s: float, rate_hz: float, *, mcap: bool = True, imu_only: bool = False,
          rigid: bool = False, prefetch: bool = True, short_slice: bool = True,
          sensors: str | None = None) -> dict:
    if not short_slice:  # the baseline: the loop's thread keeps the default EEVDF slice
        from unittest import mock

        with mock.patch("telemetry.pacing.request_slice_ns", lambda ns: None):
            return paced(duration_s, rate_hz, mcap=mcap, imu_only=imu_only, rigid=rigid,
                         prefetch=prefetch, sensors=sensors)
    sink = _sink()
    with tempfile.TemporaryDirectory() as tmp:
        cfg = RunConfig(
            _scenario(duration_s, rate_hz, rigid),
            mavlink=(f"udpout:127.0.0.1:{sink.getsockname()[1]}",),
            stream_rates=_streams(rate_hz, imu_only),
            mcap=str(Path(tmp) / "bench.mcap") if mcap else None,
            status="off", record_lateness=True, prefetch=prefetch, sensors=sensors,
        )
        runner = Runner(cfg)
        # The writer's start-up (Python, mcap, the schemas) is over before the run starts:
        # what it used so far is not the run's (os.times counts a child's whole life).
        writer = runner.recorder._proc.pid if runner.recorder is not None else None
        before = proc_cpu_s(writer) if writer is not None else 0.0
        t0 = os.times()
        busy0 = host_busy_s()
        w0 = time.monotonic()
        summary = runner.run()  # joins the MCAP writer process: its CPU time counts below
        wall = time.monotonic() - w0
        busy = host_busy_s() - busy0
        cpu, child = _cpu_s(t0, os.times())
        child -= before
    sink.close()
    out = figures(np.frombuffer(summary.lateness_s, dtype=float), rate_hz, wall, cpu, child)
    # What else kept the host's CPUs busy meanwhile (other processes, other sessions): a
    # run beside a busy neighbour is a loaded run, whatever the load average said.
    out["others_cpu_percent"] = 100.0 * max(0.0, busy - cpu - child) / wall
    p = runner.pacer
    out["skipped"] = out["samples"] - (round(duration_s * rate_hz) + 1)
    out["mcap_dropped"] = summary.mcap.dropped if summary.mcap else 0
    if hasattr(p, "spun_s"):  # (a pacer from before issue 17 spun a fixed 0.3 ms)
        out["margin_us"] = p.margin_s * 1e6
        out["spin_percent"] = 100.0 * p.spun_s / wall
    out["frames"] = summary.frames
    return out


def _values(duration_s: float, rate_hz: float, rigid: bool = False) -> list[tuple]:
    """(ms, us, roll, pitch, yaw, gyro x3, accel x3) per sample: the values the wire
    carries (mass-center rates and specific force: the references need no instruments)."""
    sc = _scenario(duration_s, rate_hz, rigid)
    st = Stepper(build_model(load_vehicle(sc.vehicle), sc), 1.0 / rate_hz, lookahead=128)
    out = []
    for k in range(round(duration_s * rate_hz) + 1):
        o = st.observe() if k == 0 else st.advance()
        att = attitude_of(o)
        out.append((round(k * 1e3 / rate_hz), round(k * 1e6 / rate_hz), att.roll_rad,
                    att.pitch_rad, att.yaw_rad, float(o.body_rate_x_rad_s),
                    float(o.body_rate_y_rad_s), float(o.body_rate_z_rad_s),
                    float(o.specific_force_x_m_s2), float(o.specific_force_y_m_s2),
                    float(o.specific_force_z_m_s2)))
    return out


def naive(duration_s: float, rate_hz: float, *, imu_only: bool = False,
          rigid: bool = False) -> dict:
    from pymavlink.dialects.v20 import common as mavlink2

    sink = _sink()
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    addr = sink.getsockname()
    sc = _scenario(duration_s, rate_hz, rigid)
    st = Stepper(build_model(load_vehicle(sc.vehicle), sc), 1.0 / rate_hz)
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    n = round(duration_s * rate_hz)
    late = np.empty(n + 1)
    t0c = os.times()
    t0 = time.monotonic()
    for k in range(n + 1):
        o = st.observe() if k == 0 else st.advance()
        att = attitude_of(o)
        ms, us = round(k * 1e3 / rate_hz), round(k * 1e6 / rate_hz)
        g = (float(o.body_rate_x_rad_s), float(o.body_rate_y_rad_s), float(o.body_rate_z_rad_s))
        a = (float(o.specific_force_x_m_s2), float(o.specific_force_y_m_s2),
             float(o.specific_force_z_m_s2))
        if not imu_only:
            tx.sendto(mav.attitude_encode(ms, att.roll_rad, att.pitch_rad, att.yaw_rad, *g)
                      .pack(mav), addr)
        tx.sendto(mav.highres_imu_encode(us, *a, *g, 0, 0, 0, 0, 0, 0, 0, 0x3F).pack(mav), addr)
        late[k] = time.monotonic() - (t0 + k / rate_hz)
        time.sleep(1.0 / rate_hz)
    wall = time.monotonic() - t0
    cpu, _ = _cpu_s(t0c, os.times())
    sink.close()
    tx.close()
    return figures(late, rate_hz, wall, cpu)


def ref_mavlink(values: list[tuple], rate_hz: float, imu_only: bool = False) -> dict:
    """pymavlink packing + sendto of the same frames, nothing else, unpaced."""
    from pymavlink.dialects.v20 import common as mavlink2

    sink = _sink()
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.connect(sink.getsockname())
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    c0 = time.process_time()
    for ms, us, r, p, y, gx, gy, gz, ax, ay, az in values:
        if not imu_only:
            tx.send(mav.attitude_encode(ms, r, p, y, gx, gy, gz).pack(mav))
            mav.seq = (mav.seq + 1) % 256
        tx.send(mav.highres_imu_encode(us, ax, ay, az, gx, gy, gz, 0, 0, 0, 0, 0, 0, 0, 0x3F)
                .pack(mav))
        mav.seq = (mav.seq + 1) % 256
    cpu = time.process_time() - c0
    sink.close()
    tx.close()
    us_per = cpu / len(values) * 1e6
    return {"cpu_us_per_sample": us_per, "cpu_percent": us_per * rate_hz / 1e4}


def ref_mcap(values: list[tuple], rate_hz: float, imu_only: bool = False,
             in_use: bool = False) -> dict:
    """The mcap library writing the recording's messages for these samples (the JSON
    already encoded: the writer's dependency cost alone), unpaced; `in_use`: the writer
    the recorder uses (McapWriter) instead."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_mcap_writer import _encoded, loop_items, mcap_library

    from telemetry.channels import WallClock

    items = loop_items(min(len(values), 5000), rate_hz)
    if imu_only:  # one frame per sample instead of two
        items = [(*it[:8], it[8][1:], *it[9:]) for it in items]
    messages = _encoded(items, WallClock(time.time_ns(), 1.0))
    with tempfile.TemporaryDirectory() as tmp:
        c0 = time.process_time()
        mcap_library(messages, Path(tmp) / "ref.mcap", fast=in_use)
        cpu = time.process_time() - c0
    us_per = cpu / len(items) * 1e6
    return {"cpu_us_per_sample": us_per, "cpu_percent": us_per * rate_hz / 1e4}


ROWS = (("samples", "{:.0f}"), ("skipped", "{:.0f}"), ("median_ms", "{:.3f}"),
        ("p99_ms", "{:.3f}"), ("max_ms", "{:.2f}"), ("late_count", "{:.0f}"),
        ("end_drift_ms", "{:.3f}"), ("stalls_gt_5ms", "{:.0f}"), ("cpu_percent", "{:.1f}"),
        ("writer_cpu_percent", "{:.1f}"), ("cpu_us_per_sample", "{:.1f}"),
        ("spin_percent", "{:.1f}"), ("margin_us", "{:.0f}"), ("mcap_dropped", "{:.0f}"),
        ("others_cpu_percent", "{:.1f}"))


def _cell(runs: list[dict], key: str, fmt: str) -> str:
    vals = [r[key] for r in runs if key in r]
    if not vals:
        return ""
    med = statistics.median(vals)
    if len(vals) == 1 or min(vals) == max(vals):
        return fmt.format(med)
    return f"{fmt.format(med)} [{fmt.format(min(vals))}-{fmt.format(max(vals))}]"


def table(results: dict[str, list[dict]]) -> str:
    cols = list(results)
    lines = ["| | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for key, fmt in ROWS:
        cells = [_cell(results[c], key, fmt) for c in cols]
        if any(cells):
            lines.append(f"| {key} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def run_case(name: str, a, rate_hz: float, imu_only: bool, values_cache: dict) -> dict:
    if name == "paced":
        return paced(a.duration, rate_hz, mcap=not a.no_mcap, imu_only=imu_only, rigid=a.rigid,
                     sensors=a.sensors)
    if name == "no-prefetch":
        return paced(a.duration, rate_hz, mcap=not a.no_mcap, imu_only=imu_only, rigid=a.rigid,
                     prefetch=False, sensors=a.sensors)
    if name == "paced-default-slice":
        return paced(a.duration, rate_hz, mcap=not a.no_mcap, imu_only=imu_only, rigid=a.rigid,
                     short_slice=False, sensors=a.sensors)
    if name == "naive":
        return naive(a.duration, rate_hz, imu_only=imu_only, rigid=a.rigid)
    key = (rate_hz, a.duration)
    if key not in values_cache:
        values_cache[key] = _values(min(a.duration, 10.0), rate_hz, a.rigid)
    if name == "ref-mavlink":
        return ref_mavlink(values_cache[key], rate_hz, imu_only)
    if name == "ref-mcap":
        return ref_mcap(values_cache[key], rate_hz, imu_only)
    if name == "ref-mcap-writer":
        return ref_mcap(values_cache[key], rate_hz, imu_only, in_use=True)
    raise ValueError(name)


def find_max(a) -> None:
    """Paced runs at increasing rates (HIGHRES_IMU every sample, MCAP on). Two limits:
    the highest rate the loop keeps up with (nothing skipped, end drift under 1 ms, the
    process under a core: `telemetry.pacing.PACED_CEILING_HZ`), and the highest with p99
    lateness under 1 ms as well."""
    print("| rate Hz | p99 ms | late | end drift ms | CPU % | writer % | spin % | skipped |\n"
          "|---|---|---|---|---|---|---|---|")
    kept = held = None
    p99_ok = True
    for rate in (1000, 2000, 3000, 4000, 5000, 6000, 8000):
        r = paced(a.duration, rate, mcap=not a.no_mcap, imu_only=True, rigid=a.rigid)
        print(f"| {rate} | {r['p99_ms']:.3f} | {r['late_count']} | {r['end_drift_ms']:.3f} | "
              f"{r['cpu_percent']:.1f} | {r['writer_cpu_percent']:.1f} | "
              f"{r.get('spin_percent', float('nan')):.1f} | {r['skipped']} |", flush=True)
        keeps_up = (r["skipped"] == 0 and r["end_drift_ms"] < 1.0
                    and r["cpu_percent"] - r["writer_cpu_percent"] < 100.0)
        if not keeps_up:
            break
        kept = rate
        p99_ok = p99_ok and r["p99_ms"] < 1.0
        if p99_ok:
            held = rate
    print(f"\nhighest rate kept up with: {kept} Hz; highest with p99 under 1 ms: {held} Hz")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds (10)")
    ap.add_argument("--rate", type=float, help="one sample rate, Hz, instead of the matrix")
    ap.add_argument("--imu-only", action="store_true",
                    help="with --rate: HIGHRES_IMU every sample, ATTITUDE at 50 Hz")
    ap.add_argument("--repeats", type=int, default=1, help="runs of each case (medians)")
    ap.add_argument("--only", action="append", metavar="CASE",
                    help="paced, paced-default-slice, no-prefetch, naive, ref-mavlink, "
                         "ref-mcap, ref-mcap-writer (repeatable)")
    ap.add_argument("--slice-us", type=float, metavar="US",
                    help="the loop thread's EEVDF slice, us (default: the run's, "
                         "telemetry.scheduler.WAKEUP_SLICE_NS)")
    ap.add_argument("--beside", type=int, default=0, metavar="N",
                    help="N processes spinning at default priority for the whole benchmark "
                         "(a busy bench: a ground station, a flight-computer double)")
    ap.add_argument("--no-mcap", action="store_true", help="paced runs without recording")
    ap.add_argument("--rigid", action="store_true", help="rigid model (no elastic modes)")
    ap.add_argument("--sensors", metavar="PRESET",
                    help="paced runs with this sensor preset (default: ideal sensors)")
    ap.add_argument("--find-max", action="store_true", help="the highest rate held")
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    a = ap.parse_args(argv)
    load0 = os.getloadavg()
    print(f"# {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
          f", numpy {np.__version__}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
          f"load average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}")
    # Started before any case and reaped after the last, so that their CPU time never
    # counts in a case's children (os.times counts a child once waited for).
    neighbours = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
                  for _ in range(a.beside)]
    if neighbours:
        print(f"# beside {len(neighbours)} spinning process(es) at default priority")
    try:
        if a.slice_us is not None:  # another slice for the loop's thread than the run's
            from unittest import mock

            with mock.patch("telemetry.pacing.WAKEUP_SLICE_NS", int(a.slice_us * 1e3)):
                return _run(a)
        return _run(a)
    finally:
        for proc in neighbours:
            proc.kill()
            proc.wait()


def _run(a) -> int:
    if a.find_max:
        find_max(a)
        return 0
    cases = a.only or ["paced", "no-prefetch", "naive", "ref-mavlink", "ref-mcap",
                       "ref-mcap-writer"]
    matrix = ([(a.rate, a.imu_only)] if a.rate else
              [(1000.0, False), (4000.0, True)])
    values_cache: dict = {}
    out = {}
    for rate_hz, imu_only in matrix:
        names = cases if (a.rate or rate_hz == 1000.0) else [
            c for c in cases if c in ("paced", "paced-default-slice", "ref-mavlink", "ref-mcap",
                                      "ref-mcap-writer")]
        results: dict[str, list[dict]] = {n: [] for n in names}
        for _ in range(a.repeats):
            for n in names:  # in turns, so that a change of load spreads over all cases
                results[n].append(run_case(n, a, rate_hz, imu_only, values_cache))
        what = "HIGHRES_IMU" if imu_only else "ATTITUDE + HIGHRES_IMU"
        print(f"\n{a.duration:g} s at {rate_hz:g} Hz, {'rigid' if a.rigid else 'elastic'} "
              f"model, {what} every sample, "
              f"{'no recording' if a.no_mcap else 'MCAP on'}; {a.repeats} run(s) per case "
              "(median [range])\n")
        print(table(results))
        out[f"{rate_hz:g}{'-imu' if imu_only else ''}"] = results
    load1 = os.getloadavg()
    print(f"\nload average after: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
