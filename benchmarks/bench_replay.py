"""Replay at scale: a long 1 kHz recording read, aligned and written to .rrd.

    python benchmarks/bench_replay.py [--duration S] [--rate HZ] [--naive N]
                                      [--logs N] [--log-duration S]

Generates a synthetic recording (default one hour at 1 kHz: 3.6 million samples per
gyro axis) as a generic CSV, then times each stage: reading it (replay.csv_reader),
aligning it against a 6 s simulated trace by cross-correlation (replay.align, over a
60 s window around the event), resampling and the metrics (replay.metrics), and writing the
overlay with `rr.send_columns` (replay.overlay). Peak memory: tracemalloc's peak of
Python/numpy allocations for each stage and the process's maximum resident set size.
For comparison, a naive loop with one `rr.log` per sample on the first N samples
(default 20 000) gives a per-sample cost, extrapolated to the whole recording.
Then a several-log comparison (default ten recordings of 120 s at 1 kHz, each its own
clock offset, as CSV): every one read (with the time-base checks), auto-aligned on the
same simulation within +-60 s (`replay.session.compare_flight`), and all overlaid in one
.rrd, as `burnout replay a.csv b.csv ... --sim SIM --rrd out.rrd` does.
Rerun analytics are off (CI=1 and a private XDG_CONFIG_HOME).
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from telemetry.trace import Trace


def _stage(name: str, fn, results: list):
    tracemalloc.start()
    t0 = time.perf_counter()
    out = fn()
    wall = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    results.append((name, wall, peak))
    print(f"{name:<34}{wall:>9.2f} s{peak / 1e6:>10.0f} MB peak")
    return out


def make_csv(path: Path, duration_s: float, rate_hz: float, offset_s: float) -> int:
    """A CSV of gyro x/y/z (rad/s) and axial accel: boost, burnout at 5 s of simulated
    time, then a decaying coning oscillation and noise, on a clock shifted by offset_s."""
    rng = np.random.default_rng(0)
    n = round(duration_s * rate_hz)
    with open(path, "w") as fh:
        fh.write("time,gx,gy,gz,ax\n")
        block = 200_000  # written in blocks: bounded memory
        for i0 in range(0, n, block):
            t = (np.arange(i0, min(n, i0 + block)) / rate_hz) - 30.0  # sim time
            env = np.exp(-0.05 * np.clip(t, 0, None))
            gx = 27.7 + 0.01 * rng.standard_normal(t.size)
            gy = 0.5 * env * np.sin(2 * np.pi * 6.4 * t) + 0.01 * rng.standard_normal(t.size)
            gz = 0.5 * env * np.cos(2 * np.pi * 6.4 * t) + 0.01 * rng.standard_normal(t.size)
            ax = np.where(t < 0.7, 40.0, -20.0) + 0.5 * rng.standard_normal(t.size)
            data = np.column_stack([t - offset_s, gx, gy, gz, ax])
            np.savetxt(fh, data, fmt="%.6f", delimiter=",")
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3600.0, help="recording length (s)")
    ap.add_argument("--rate", type=float, default=1000.0, help="sample rate (Hz)")
    ap.add_argument("--naive", type=int, default=20_000, help="samples for the rr.log loop")
    ap.add_argument("--logs", type=int, default=10, help="recordings in the comparison")
    ap.add_argument("--log-duration", type=float, default=120.0,
                    help="length of each compared recording (s)")
    ap.add_argument("--skip-long", action="store_true", help="only the several-log comparison")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_replay_"))
    os.environ.update(CI="1", XDG_CONFIG_HOME=str(tmp / "xdg"))

    if not args.skip_long:
        _long(args, tmp)
    _several(args, tmp)
    print(f"max resident set size: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3:.0f}"
          " MB")


def _several(args, tmp: Path) -> None:
    """Ten recordings compared with one simulation and overlaid in one .rrd."""
    import scipy.ndimage  # noqa: F401 - imported before the clock starts, as the CLI has

    from replay.load import load_recording
    from replay.session import compare_flight, flights_table

    ts = np.arange(-1.0, 6.0, 0.001)
    gy, gz = _coning(ts)
    sim = Trace(ts, {"gyro_x_rad_s": np.full(ts.size, 27.7), "gyro_y_rad_s": gy,
                     "gyro_z_rad_s": gz})
    paths, offsets = [], []
    t0 = time.perf_counter()
    for k in range(args.logs):
        off = -20.0 - 3.3 * k
        p = tmp / f"flight{k:02d}.csv"
        _write_flight(p, args.log_duration, args.rate, off, seed=k)
        paths.append(p)
        offsets.append(off)
    print(f"\n{args.logs} recordings of {args.log_duration:g} s at {args.rate:g} Hz generated "
          f"in {time.perf_counter() - t0:.1f} s (not timed below)")
    results: list = []
    recs = _stage(f"read {args.logs} CSVs", lambda: [
        load_recording(p, columns="t=time,gx=gx,gy=gy,gz=gz,ax=ax") for p in paths], results)
    flights = _stage(f"align + metrics x{args.logs}", lambda: [
        compare_flight(p.name, r, sim, "auto", max_lag_s=60.0) for p, r in zip(
            paths, recs, strict=True)], results)
    errs = [abs(fl.alignment.offset_s - o) * 1e3 for fl, o in zip(flights, offsets, strict=True)]
    print(f"  offset errors: max {max(errs):.3f} ms over {len(flights)} recordings")
    print(flights_table(flights).splitlines()[0])

    def overlay():
        from burnout.commands.replay import _overlay_data
        from replay.overlay import write_rrd

        data = _overlay_data(flights, None, (), "bench")
        return write_rrd(data, tmp / "several.rrd")

    _stage(f"write one .rrd, {args.logs} flights", overlay, results)
    total = sum(r[1] for r in results)
    print(f"  several-log total {total:.2f} s")


def _coning(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Transverse rates (rad/s): quiet before burnout (t = 0), then a coning oscillation
    whose frequency drifts and amplitude decays, so one lag fits."""
    env = np.where(t > 0, np.exp(-0.3 * np.clip(t, 0, None)), 0.0)
    phase = 2 * np.pi * (6.4 * t + 0.3 * t * t)
    return 0.5 * env * np.sin(phase), 0.5 * env * np.cos(phase)


def _write_flight(path: Path, duration_s: float, rate_hz: float, offset_s: float,
                  seed: int) -> None:
    rng = np.random.default_rng(seed)
    t = np.arange(round(duration_s * rate_hz)) / rate_hz - duration_s / 2
    gx = 27.7 + 0.01 * rng.standard_normal(t.size)
    gy, gz = _coning(t)
    gy = gy + 0.02 * rng.standard_normal(t.size)
    gz = gz + 0.02 * rng.standard_normal(t.size)
    ax = np.where(t < 0.7, 40.0, -20.0) + 0.5 * rng.standard_normal(t.size)
    with open(path, "w") as fh:
        fh.write("time,gx,gy,gz,ax\n")
        np.savetxt(fh, np.column_stack([t - offset_s, gx, gy, gz, ax]), fmt="%.6f",
                   delimiter=",")


def _long(args, tmp: Path) -> None:
    from replay.align import align_auto
    from replay.csv_reader import read_generic
    from replay.metrics import coning_envelope, dominant_frequency
    from replay.overlay import OverlayData, write_rrd

    offset = -1234.5678
    csv_path = tmp / "long.csv"
    print(f"recording: {args.duration:g} s at {args.rate:g} Hz")
    t0 = time.perf_counter()
    n = make_csv(csv_path, args.duration, args.rate, offset)
    print(f"generated {n} samples/axis, {csv_path.stat().st_size / 1e6:.0f} MB CSV in "
          f"{time.perf_counter() - t0:.1f} s (not timed below)")
    results: list = []
    rec = _stage("read CSV", lambda: read_generic(csv_path, "t=time,gx=gx,gy=gy,gz=gz,ax=ax"),
                 results)
    ts = np.arange(-1.0, 6.0, 0.001)
    env = np.exp(-0.05 * np.clip(ts, 0, None))
    sim = Trace(ts, {"gyro_y_rad_s": 0.5 * env * np.sin(2 * np.pi * 6.4 * ts),
                     "gyro_z_rad_s": 0.5 * env * np.cos(2 * np.pi * 6.4 * ts)})

    def align():
        # Cross-correlate over a window: the 60 s of the recording around the expected
        # event, as a user would with --max-lag; the full hour would also work (FFT).
        win = (rec.t_s > -offset - 30) & (rec.t_s < -offset + 30)
        sub = Trace(rec.t_s[win], {k: v[win] for k, v in rec.channels.items()})
        return align_auto(sub, sim)

    a = _stage("align (xcorr, 60 s window)", align, results)
    err_ms = (a.offset_s - offset) * 1e3
    print(f"  offset {a.offset_s:.5f} s (true {offset:.5f}), error {err_ms:.3f} ms, "
          f"confidence {a.confidence:.3f}")

    def resample_and_metrics():
        # as `burnout replay LONG.csv --align OFFSET` does (replay.session)
        from replay.session import compare_flight

        fl = compare_flight("long", rec, None, repr(a.offset_s))
        return fl.recorded, fl.t_s, fl.metrics

    rec_c, t, _m = _stage("resample + metrics", resample_and_metrics, results)
    env_r, unit = coning_envelope(rec_c, angle=False)
    spec = {f"recorded/{ax}": dominant_frequency(t, rec_c.channels[f"gyro_{ax}_rad_s"])
            for ax in "xyz"}
    data = OverlayData(t, {ax: rec_c.channels[f"gyro_{ax}_rad_s"] for ax in "xyz"}, None,
                       env_r, None, unit, 0.0873, spec, [], "bench", "bench")
    rrd = tmp / "long.rrd"
    _stage("write .rrd (send_columns)", lambda: write_rrd(data, rrd), results)
    print(f"  {rrd.stat().st_size / 1e6:.0f} MB .rrd")

    import rerun as rr

    k = min(args.naive, n)

    def naive():
        r = rr.RecordingStream("bench_naive")
        r.save(str(tmp / "naive.rrd"))
        y = rec_c.channels["gyro_y_rad_s"][:k]
        for i in range(k):
            r.set_time("time", duration=float(t[i]))
            r.log("/recorded/gyro/y", rr.Scalars(float(y[i])))
        r.flush()
        r.disconnect()

    _stage(f"naive rr.log loop, {k} samples", naive, results)
    per = results[-1][1] / k
    print(f"  {per * 1e6:.1f} us/sample: the whole recording (4 series x {n}) would take "
          f"{per * 4 * n:.0f} s one rr.log at a time")
    fast = results[3][1] / (4 * n)
    print(f"  send_columns: {fast * 1e6:.3f} us/sample ({per / fast:.0f}x faster)")
    print(f"  one-hour total (read, align, resample + metrics, write): "
          f"{sum(r[1] for r in results[:4]):.2f} s")
    # In-run baseline for the read: numpy's parser alone on the same file, so the cost of
    # the time-base and plausibility checks reads as a ratio whatever the machine's load.
    _stage("baseline: np.loadtxt alone", lambda: np.loadtxt(
        csv_path, delimiter=",", skiprows=1, dtype=float, ndmin=2), results)
    print(f"  read / np.loadtxt: {results[0][1] / results[-1][1]:.2f}")


if __name__ == "__main__":
    main()
