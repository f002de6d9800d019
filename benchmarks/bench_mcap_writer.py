"""Per-sample cost of the MCAP writer process, on the samples the 1 kHz loop hands it.

    .venv/bin/python benchmarks/bench_mcap_writer.py [--samples N] [--repeats R]
                                                     [--baseline-rev REV] [--imu-only]

The items are what `burnout run` at 1 kHz with ATTITUDE + HIGHRES_IMU every sample
queues for the recorder: each sample (case `normal`, ideal sensors) with its two
MAVLink frames, packed by the vehicle's own encoders (`--imu-only`: HIGHRES_IMU alone,
the 4 kHz case). Timed on the same items, medians of `repeats` rounds, process CPU time
per sample:

- the baseline: the writer as it was before issue 17 (`--baseline-rev`, default
  9a351ef: its `_Writer` and `Encoder`, read from git, the `mcap` library's Writer), in
  the same run;
- burnout's writer (`telemetry.mcap_recorder._Writer`: the JSON encoding and
  `telemetry.mcap_writer.McapWriter`, zstd chunks) as the recorder runs it, and the same
  with the `mcap` library's Writer in its place (the same file, byte for byte: it checks);
- the JSON encoding alone (`telemetry.channels.Encoder`), and the baseline's;
- dependency-only references on the same messages (bytes already encoded): the `mcap`
  library's Writer, burnout's McapWriter, and foxglove-sdk's MCAPWriter (compiled; it
  writes a channel only with its first message, so not what the recorder uses:
  docs/benchmarks.md, "MCAP writer").

The writer runs in its own process, off the real-time loop; its CPU still counts in the
loop's share of a core (docs/benchmarks.md, "MCAP writer").
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.instruments import InstrumentedStepper, build_instruments
from sim.integrate import Stepper
from sim.model import Observation, build_model
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle
from telemetry.attitude import attitude_of
from telemetry.channels import TOPICS, Encoder, WallClock, pack_sample, schemas
from telemetry.mavlink_frames import make_encoder, pack
from telemetry.mcap_recorder import _Writer
from telemetry.mcap_writer import McapWriter

ROOT = Path(__file__).resolve().parents[1]
BASELINE_REV = "9a351ef"  # the last commit before issue 17's writer changes


def cpu_timed_rounds(fns: list[Callable[[], int]], repeats: int) -> list[tuple[float, int]]:
    """Median process CPU time (s) of each function and its last result, timed in rounds
    (each round calls every one once, after one warm-up each), so that a burst of load
    on a shared machine falls on every row rather than on one."""
    outs = [fn() for fn in fns]
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for k, fn in enumerate(fns):
            t0 = time.process_time()
            outs[k] = fn()
            times[k].append(time.process_time() - t0)
    return [(statistics.median(t), out) for t, out in zip(times, outs, strict=True)]


def loop_items(n: int, rate_hz: float = 1000.0) -> list[tuple]:
    """n packed samples as the run loop queues them, two frames each."""
    sc = load_scenario("normal").with_overrides({"rate_hz": rate_hz})
    vehicle = load_vehicle(sc.vehicle)
    st = InstrumentedStepper(Stepper(build_model(vehicle, sc), 1.0 / rate_hz),
                             build_instruments(vehicle, sc, None))
    enc = make_encoder(2, 1, 1)
    names = Observation.names()
    out = []
    for k in range(n):
        o, rd = st.first() if k == 0 else st.advance()
        att = attitude_of(o)
        t = float(o.t_s)
        ms, us = round(t * 1e3), round(t * 1e6)
        g, a = rd.gyro_rad_s, rd.accel_m_s2
        frames = [(t, pack(enc.attitude_encode(ms, att.roll_rad, att.pitch_rad, att.yaw_rad,
                                               *g), enc), "ATTITUDE"),
                  (t, pack(enc.highres_imu_encode(us, *a, *g, 0, 0, 0, 0, 0, 0, 0, 0x3F),
                           enc), "HIGHRES_IMU")]
        out.append(pack_sample(k, names, o, rd, att, frames, []))
    return out


def burnout_writer(items: list[tuple], clock: WallClock, path: Path,
                   writer_class: type | None = None) -> int:
    with open(path, "wb") as f:
        w = _Writer(f, {"run": {"x": "1"}}, 512 * 1024, dict.fromkeys(TOPICS, 0),
                    Observation.names(), clock, writer_class=writer_class)
        for it in items:
            w.item(it)
        w.finish()
    return path.stat().st_size


def _module_at(rev: str, rel: str, name: str):
    """The module `rel` as it was at git revision `rev` (None without git or the rev)."""
    try:
        src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{rel}"],
                             capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    spec = importlib.util.spec_from_loader(name, loader=None)
    assert spec is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # dataclasses look their module up
    exec(compile(src, f"{rev}:{rel}", "exec"), mod.__dict__)
    return mod


def baseline_writer(old_recorder, old_channels, items: list[tuple], clock: WallClock,
                    path: Path) -> int:
    """The writer before issue 17: its _Writer (mcap library) with its Encoder."""
    names = Observation.names()
    with open(path, "wb") as f:
        w = old_recorder._Writer(f, {"run": {"x": "1"}}, 512 * 1024,
                                 dict.fromkeys(TOPICS, 0), names, clock)
        w.encoder = old_channels.Encoder(names)
        for it in items:
            w.item(it)
        w.finish()
    return path.stat().st_size


def encode_only(items: list[tuple], clock: WallClock, path: Path,
                encoder_class: type = Encoder) -> int:
    enc = encoder_class(Observation.names())
    n = 0
    for it in items:
        for _topic, _t, _seq, data in enc.encode(it, clock):
            n += len(data)
    return n


def _encoded(items: list[tuple], clock: WallClock) -> list[tuple[str, int, int | None, bytes]]:
    enc = Encoder(Observation.names())
    return [(topic, clock.ns(t), seq, data) for it in items
            for topic, t, seq, data in enc.encode(it, clock)]


def mcap_library(messages, path: Path, fast: bool = False) -> int:
    """The mcap library's Writer alone (`fast`: burnout's McapWriter, the same file):
    the same messages, already encoded."""
    from mcap.writer import CompressionType, Writer

    with open(path, "wb") as f:
        w = (McapWriter(f, chunk_size=512 * 1024) if fast else
             Writer(f, chunk_size=512 * 1024, compression=CompressionType.ZSTD))
        w.start(profile="", library="bench")
        ids = {}
        for topic in TOPICS:
            sid = w.register_schema(topic, "jsonschema", b"{}")
            ids[topic] = w.register_channel(topic, "json", sid)
        counts = dict.fromkeys(TOPICS, 0)
        for topic, ns, seq, data in messages:
            w.add_message(ids[topic], ns, data, ns, counts[topic] if seq is None else seq)
            counts[topic] += 1
        w.finish()
    return path.stat().st_size


def foxglove_sdk(messages, path: Path) -> int:
    import foxglove
    from foxglove.mcap import MCAPWriteOptions

    ctx = foxglove.Context()
    chans = {t: foxglove.Channel(t, schema=s, context=ctx) for t, (_n, s) in
             schemas(Observation.names()).items()}
    opts = MCAPWriteOptions(chunk_size=512 * 1024, compression_threads=0)
    with foxglove.open_mcap(path, allow_overwrite=True, context=ctx, writer_options=opts):
        for topic, ns, _seq, data in messages:
            chans[topic].log(data, log_time=ns)
    return path.stat().st_size


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=5000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--imu-only", action="store_true",
                    help="one frame a sample (HIGHRES_IMU only, the 4 kHz case)")
    ap.add_argument("--baseline-rev", default=BASELINE_REV,
                    help="git revision of the writer to compare with (default %(default)s)")
    a = ap.parse_args(argv)
    from mcap.writer import Writer

    items = loop_items(a.samples)
    if a.imu_only:
        items = [(*it[:8], it[8][1:], *it[9:]) for it in items]
    clock = WallClock(time.time_ns(), 1.0)
    messages = _encoded(items, clock)
    old_channels = _module_at(a.baseline_rev, "telemetry/channels.py", "_baseline_channels")
    old_recorder = _module_at(a.baseline_rev, "telemetry/mcap_recorder.py",
                              "_baseline_mcap_recorder")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        p, q = Path(tmp) / "x.mcap", Path(tmp) / "y.mcap"
        burnout_writer(items, clock, p)
        burnout_writer(items, clock, q, Writer)
        if p.read_bytes() != q.read_bytes():
            raise SystemExit("McapWriter and the mcap library's Writer differ")
        cases = []
        if old_channels is not None and old_recorder is not None:
            cases += [(f"before ({a.baseline_rev}): encoding + mcap library",
                       lambda: baseline_writer(old_recorder, old_channels, items, clock, p))]
        else:
            print(f"(no baseline: git revision {a.baseline_rev} not readable)")
        cases += [("burnout's writer: encoding + McapWriter",
                   lambda: burnout_writer(items, clock, p)),
                  ("the same with the mcap library's Writer",
                   lambda: burnout_writer(items, clock, p, Writer)),
                  ("JSON encoding alone (telemetry.channels.Encoder)",
                   lambda: encode_only(items, clock, p))]
        if old_channels is not None:
            cases += [(f"JSON encoding alone, before ({a.baseline_rev})",
                       lambda: encode_only(items, clock, p, old_channels.Encoder))]
        cases += [("reference: mcap library's Writer alone, same messages",
                   lambda: mcap_library(messages, p)),
                  ("reference: burnout's McapWriter alone, same messages",
                   lambda: mcap_library(messages, p, fast=True)),
                  ("reference: foxglove-sdk MCAPWriter, same messages",
                   lambda: foxglove_sdk(messages, p))]
        for (name, _fn), (t, size) in zip(cases, cpu_timed_rounds([fn for _n, fn in cases],
                                                                  a.repeats), strict=True):
            rows.append((name, t / a.samples * 1e6, size))
    print(f"{a.samples} samples, {len(messages) / a.samples:.1f} messages per sample; "
          f"median of {a.repeats} rounds (each round times every row once), process CPU "
          "time\n")
    print("| writer | us per sample | ratio to the first row | output bytes |\n"
          "|---|---|---|---|")
    base = rows[0][1]
    for name, us, size in rows:
        print(f"| {name} | {us:.1f} | {us / base:.2f} | {size / 1e6:.2f} MB |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
