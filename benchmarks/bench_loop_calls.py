"""Where the real-time loop's time goes, call by call, paced and unpaced.

    python benchmarks/bench_loop_calls.py [--rate 1000] [--duration 8] [--no-mcap]

`burnout run`'s loop (`telemetry.runner.Runner`, as bench_pacing.py's paced case: the
elastic `normal` scenario, MAVLink to a loopback socket, MCAP on; ATTITUDE + HIGHRES_IMU
every sample at 1 kHz, HIGHRES_IMU only above) with each of its per-sample calls wrapped
in a `time.perf_counter_ns` timer: the instruments' `advance`, the chunk phases in the
slack (`work`), the attitude, the vehicle's `on_sample` (the streams: fields, frames, the
two sends), the recorder's `sample` and `pump` (its pickling and send counted apart), and
the pacer's `wait`. Run twice: paced (speed 1) and unpaced (`--speed max`, where the
model's chunks go to a worker thread, so `advance` holds them). Microseconds per sample,
wall time of each call (CPU-bound calls: their CPU, give or take a preemption); the
loop thread's CPU (`time.thread_time`) beside. The wrappers cost some 0.3 us a call.

What it shows on the project's VM: the same calls cost three to four times as much
paced as back to back (the interpreter's code and data are cold after each sleep), which
is why the loop computes what it can a chunk at a time (telemetry.sample_prep).
"""

from __future__ import annotations

import argparse
import os
import pickle
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_pacing as bp

import telemetry.attitude as attitude_module
from telemetry.runner import RunConfig, Runner


def _wrap(obj, name: str, key: str, acc: dict[str, int]) -> None:
    f = getattr(obj, name)
    clock = time.perf_counter_ns

    def timed(*args, **kwargs):
        t = clock()
        try:
            return f(*args, **kwargs)
        finally:
            acc[key] += clock() - t

    setattr(obj, name, timed)


def measure(rate_hz: float, duration_s: float, mcap: bool, paced: bool) -> dict:
    acc: dict[str, int] = defaultdict(int)
    sink = bp._sink()
    real_attitude = attitude_module.attitude_of
    real_dumps = pickle.dumps
    _wrap(attitude_module, "attitude_of", "attitude (per sample)", acc)

    def dumps(*args, **kwargs):
        t = time.perf_counter_ns()
        try:
            return real_dumps(*args, **kwargs)
        finally:
            acc["  recorder: pickling (in pump)"] += time.perf_counter_ns() - t

    pickle.dumps = dumps  # type: ignore[assignment]
    try:
        with tempfile.TemporaryDirectory() as tmp:
            cfg = RunConfig(
                bp._scenario(duration_s, rate_hz),
                mavlink=(f"udpout:127.0.0.1:{sink.getsockname()[1]}",),
                stream_rates=bp._streams(rate_hz, rate_hz > 1000),
                mcap=str(Path(tmp) / "calls.mcap") if mcap else None,
                status="off", speed=1.0 if paced else None)
            runner = Runner(cfg)
            _wrap(runner.instruments, "advance", "instruments.advance", acc)
            _wrap(runner.instruments, "work", "chunk phases in the slack (work)", acc)
            _wrap(runner.vehicle, "on_sample", "vehicle.on_sample (streams, sends)", acc)
            _wrap(runner.pacer, "wait", "pacer.wait (sleep, spin: wall)", acc)
            if runner.recorder is not None:
                _wrap(runner.recorder, "sample", "recorder.sample", acc)
                _wrap(runner.recorder, "pump", "recorder.pump", acc)
                _wrap(runner.recorder, "_send_some", "  recorder: send (in pump)", acc)
            t0 = time.thread_time()
            summary = runner.run()
            thread_s = time.thread_time() - t0
    finally:
        attitude_module.attitude_of = real_attitude
        pickle.dumps = real_dumps  # type: ignore[assignment]
        sink.close()
    n = summary.samples
    out = {k: v / n / 1e3 for k, v in acc.items()}
    out["loop thread CPU"] = thread_s / n * 1e6
    out["pacer spin"] = runner.pacer.spun_s / n * 1e6
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--duration", type=float, default=8.0)
    ap.add_argument("--no-mcap", action="store_true")
    a = ap.parse_args(argv)
    load = os.getloadavg()
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; {a.rate:g} Hz, {a.duration:g} s, "
          f"{'no recording' if a.no_mcap else 'MCAP on'}")
    paced = measure(a.rate, a.duration, not a.no_mcap, paced=True)
    unpaced = measure(a.rate, a.duration, not a.no_mcap, paced=False)
    print("\n| us per sample | paced | unpaced (`--speed max`) |\n|---|---|---|")
    for key in sorted(paced, key=lambda k: -paced[k]):
        print(f"| {key} | {paced[key]:.1f} | {unpaced.get(key, 0.0):.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
