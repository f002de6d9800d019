"""Per-sample cost of the MCAP writer process, on the samples the 1 kHz loop hands it.

    .venv/bin/python benchmarks/bench_mcap_writer.py [--samples N] [--repeats R]

The items are what `burnout run` at 1 kHz with ATTITUDE + HIGHRES_IMU every sample
queues for the recorder: each sample (case `normal`, ideal sensors) with its two
MAVLink frames, packed by the vehicle's own encoders. Timed on the same items, medians
of `repeats`, process CPU time per sample:

- burnout's writer (`telemetry.mcap_recorder._Writer`: the JSON encoding and the `mcap`
  library's writer, zstd chunks) as the recorder runs it;
- the JSON encoding alone (`telemetry.channels.Encoder`);
- dependency-only references: the `mcap` library writing the same messages (bytes
  already encoded: its own cost, the floor for this writer), and foxglove-sdk's
  MCAPWriter writing them.

The writer runs in its own process, off the real-time loop; its CPU still counts in the
loop's share of a core (docs/benchmarks.md, "MCAP writer").
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from timing import cpu_timed  # benchmarks/timing.py (scripts run from their folder)

from sim.instruments import InstrumentedStepper, build_instruments
from sim.integrate import Stepper
from sim.model import Observation, build_model
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle
from telemetry.attitude import attitude_of
from telemetry.channels import TOPICS, Encoder, WallClock, pack_sample, schemas
from telemetry.mavlink_frames import make_encoder, pack
from telemetry.mcap_recorder import _Writer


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


def burnout_writer(items: list[tuple], clock: WallClock, path: Path) -> int:
    with open(path, "wb") as f:
        w = _Writer(f, {"run": {"x": "1"}}, 512 * 1024, dict.fromkeys(TOPICS, 0),
                    Observation.names(), clock)
        for it in items:
            w.item(it)
        w.finish()
    return path.stat().st_size


def encode_only(items: list[tuple], clock: WallClock, path: Path) -> int:
    enc = Encoder(Observation.names())
    n = 0
    for it in items:
        for _topic, _t, _seq, data in enc.encode(it, clock):
            n += len(data)
    return n


def _encoded(items: list[tuple], clock: WallClock) -> list[tuple[str, int, int | None, bytes]]:
    enc = Encoder(Observation.names())
    return [(topic, clock.ns(t), seq, data) for it in items
            for topic, t, seq, data in enc.encode(it, clock)]


def mcap_library(messages, path: Path) -> int:
    """The mcap library alone: the same messages, already encoded."""
    from mcap.writer import CompressionType, Writer

    with open(path, "wb") as f:
        w = Writer(f, chunk_size=512 * 1024, compression=CompressionType.ZSTD)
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
    a = ap.parse_args(argv)
    items = loop_items(a.samples)
    clock = WallClock(time.time_ns(), 1.0)
    messages = _encoded(items, clock)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "x.mcap"
        cases = (("burnout's writer (encoding + mcap library)",
                  lambda: burnout_writer(items, clock, p)),
                 ("JSON encoding alone (telemetry.channels.Encoder)",
                  lambda: encode_only(items, clock, p)),
                 ("reference: mcap library alone, same messages",
                  lambda: mcap_library(messages, p)),
                 ("reference: foxglove-sdk MCAPWriter, same messages",
                  lambda: foxglove_sdk(messages, p)))
        for name, fn in cases:
            t, size = cpu_timed(fn, a.repeats)
            rows.append((name, t / a.samples * 1e6, size))
    print(f"{a.samples} samples, {len(messages) / a.samples:.1f} messages per sample; "
          f"median of {a.repeats}, process CPU time\n")
    print("| writer | us per sample | ratio to burnout's | output bytes |\n|---|---|---|---|")
    base = rows[0][1]
    for name, us, size in rows:
        print(f"| {name} | {us:.1f} | {us / base:.2f} | {size / 1e6:.2f} MB |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
