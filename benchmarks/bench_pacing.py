"""Pacing benchmark: the real-time loop against a naive time.sleep(1/rate) loop.

    python benchmarks/bench_pacing.py --duration 20

The paced run is `telemetry.runner` as `burnout run` uses it: 1 kHz sample stepping,
ATTITUDE and HIGHRES_IMU at 1 kHz (one of each per sample), the default other
streams, an MCAP recording, MAVLink to a loopback UDP socket. For each sample it
records lateness (release time minus deadline t0 + k/rate). The naive loop does the
same stepping and sends the same two messages, then sleeps 1/rate; its lateness is
measured against the same absolute schedule (so its drift shows). Reported: median,
p99 and max lateness, late count (> 0.25 ms), drift at the end, CPU use (process
time / wall time, the MCAP writer process included), and stalls (gaps between
consecutive sends > 5 ms).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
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


def figures(lateness_s: np.ndarray, rate_hz: float, wall_s: float, cpu_s: float) -> dict:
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
        "max_gap_ms": float(gaps.max() * 1e3) if gaps.size else 0.0,
        "cpu_percent": 100.0 * cpu_s / wall_s,
        "wall_s": wall_s,
    }


def paced(duration_s: float, rate_hz: float, mcap: bool, rigid: bool = False,
          prefetch: bool = True) -> dict:
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    with tempfile.TemporaryDirectory() as tmp:
        sc = load_scenario("normal").with_overrides(
            {"duration_s": duration_s, "rate_hz": rate_hz, "rigid": rigid})
        cfg = RunConfig(
            sc, mavlink=(f"udpout:127.0.0.1:{sink.getsockname()[1]}",),
            stream_rates=(("ATTITUDE", rate_hz), ("HIGHRES_IMU", rate_hz)),
            mcap=str(Path(tmp) / "bench.mcap") if mcap else None,
            status="off", record_lateness=True, prefetch=prefetch,
        )
        runner = Runner(cfg)
        t0 = os.times()
        w0 = time.monotonic()
        summary = runner.run()  # joins the MCAP writer process: its CPU time counts below
        wall = time.monotonic() - w0
        t1 = os.times()
        cpu = (t1.user - t0.user + t1.system - t0.system
               + t1.children_user - t0.children_user
               + t1.children_system - t0.children_system)
    sink.close()
    out = figures(np.frombuffer(summary.lateness_s, dtype=float), rate_hz, wall, cpu)
    out["frames"] = summary.frames
    out["pacer_late_count"] = summary.pacer.late
    out["mcap_dropped"] = summary.mcap.dropped if summary.mcap else 0
    return out


def naive(duration_s: float, rate_hz: float, rigid: bool = False) -> dict:
    from pymavlink.dialects.v20 import common as mavlink2

    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    addr = sink.getsockname()
    sc = load_scenario("normal").with_overrides(
        {"duration_s": duration_s, "rate_hz": rate_hz, "rigid": rigid})
    st = Stepper(build_model(load_vehicle(sc.vehicle), sc), 1.0 / rate_hz)
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    n = round(duration_s * rate_hz)
    late = np.empty(n + 1)
    c0 = time.process_time()
    t0 = time.monotonic()
    for k in range(n + 1):
        o = st.observe() if k == 0 else st.advance()
        att = attitude_of(o)
        ms, us = round(k * 1e3 / rate_hz), round(k * 1e6 / rate_hz)
        # The mass-center values as they are (no instrument stations): the pacing is
        # what this loop measures.
        g = (float(o.body_rate_x_rad_s), float(o.body_rate_y_rad_s), float(o.body_rate_z_rad_s))
        a = (float(o.specific_force_x_m_s2), float(o.specific_force_y_m_s2),
             float(o.specific_force_z_m_s2))
        tx.sendto(mav.attitude_encode(ms, att.roll_rad, att.pitch_rad, att.yaw_rad, *g)
                  .pack(mav), addr)
        tx.sendto(mav.highres_imu_encode(us, *a, *g, 0, 0, 0, 0, 0, 0, 0, 0x3F).pack(mav), addr)
        late[k] = time.monotonic() - (t0 + k / rate_hz)
        time.sleep(1.0 / rate_hz)
    wall, cpu = time.monotonic() - t0, time.process_time() - c0
    sink.close()
    tx.close()
    return figures(late, rate_hz, wall, cpu)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="simulated seconds (60)")
    ap.add_argument("--rate", type=float, default=1000.0, help="sample rate, Hz (1000)")
    ap.add_argument("--no-mcap", action="store_true", help="paced run without recording")
    ap.add_argument("--skip-naive", action="store_true")
    ap.add_argument("--skip-no-prefetch", action="store_true",
                    help="skip the paced run without the Stepper's prefetch worker")
    ap.add_argument("--rigid", action="store_true", help="rigid model (no elastic modes)")
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    a = ap.parse_args(argv)
    results = {"paced": paced(a.duration, a.rate, not a.no_mcap, a.rigid)}
    if not a.skip_no_prefetch:  # the same paced run computing each chunk at its deadline
        results["no-prefetch"] = paced(a.duration, a.rate, not a.no_mcap, a.rigid, False)
    if not a.skip_naive:
        results["naive"] = naive(a.duration, a.rate, a.rigid)
    keys = ("samples", "median_ms", "p99_ms", "max_ms", "late_count", "end_drift_ms",
            "stalls_gt_5ms", "max_gap_ms", "cpu_percent", "wall_s")
    print(f"{a.duration:g} s at {a.rate:g} Hz, {'rigid' if a.rigid else 'elastic'} model, "
          "ATTITUDE + HIGHRES_IMU per sample"
          f"{'' if a.no_mcap else ', MCAP on (paced run)'}")
    print(f"{'':16}" + "".join(f"{k:>12}" for k in results))
    for k in keys:
        print(f"{k:16}" + "".join(f"{r[k]:12.3f}" if isinstance(r[k], float) else f"{r[k]:12d}"
                                  for r in results.values()))
    print("paced frames:", results["paced"]["frames"],
          "MCAP samples dropped:", results["paced"]["mcap_dropped"])
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
