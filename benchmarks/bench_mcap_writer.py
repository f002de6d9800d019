"""Per-sample cost of the MCAP writer process: burnout's writer (mcap library, JSON) against
foxglove-sdk's MCAP writer fed the same JSON messages, on the same packed samples.

    .venv/bin/python benchmarks/bench_mcap_writer.py [--samples N] [--repeats R]

Both write zstd-compressed chunks to a temporary file; the figure is the median over
`repeats` of the time per sample (its 6 sample messages plus its share of MAVLink frames),
and the ratio foxglove-sdk / mcap library from the same run. The writer runs in its own
process, off the real-time loop: this is its throughput, not a cost paid by the pacing.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from telemetry.sensors import attitude_of, ideal_readings

from benchmarks.timing import timed
from sim.integrate import Stepper
from sim.model import Observation, build_model
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle
from telemetry.channels import Encoder, WallClock, pack_sample, schemas
from telemetry.mcap_recorder import TOPICS, _Writer

FRAME = bytes.fromhex("fd1c0000000101690000") + bytes(28) + b"\x00\x00"  # a HIGHRES_IMU-sized frame


def _items(n: int) -> list[tuple]:
    sc = load_scenario("normal")
    st = Stepper(build_model(load_vehicle(sc.vehicle), sc), 1e-3)
    names = Observation.names()
    out = []
    for k in range(n):
        o = st.observe() if k == 0 else st.advance()
        frames = [(float(o.t_s), FRAME, "HIGHRES_IMU")] if k % 4 == 0 else []
        out.append(pack_sample(k, names, o, ideal_readings(o), attitude_of(o), frames, []))
    return out


def mcap_library(items: list[tuple], clock: WallClock, path: Path) -> int:
    with open(path, "wb") as f:
        w = _Writer(f, {"run": {"x": "1"}}, 512 * 1024, dict.fromkeys(TOPICS, 0),
                    Observation.names(), clock)
        for it in items:
            w.item(it)
        w.finish()
    return path.stat().st_size


def foxglove_sdk(items: list[tuple], clock: WallClock, path: Path) -> int:
    import foxglove
    from foxglove.mcap import MCAPWriteOptions

    names = Observation.names()
    ctx = foxglove.Context()
    chans = {t: foxglove.Channel(t, schema=s, context=ctx) for t, (_n, s) in
             schemas(names).items()}
    opts = MCAPWriteOptions(chunk_size=512 * 1024, compression_threads=0)
    with foxglove.open_mcap(path, allow_overwrite=True, context=ctx, writer_options=opts):
        enc = Encoder(names)
        for it in items:
            for topic, t_s, _seq, data in enc.encode(it, clock):
                chans[topic].log(data, log_time=clock.ns(t_s))
    return path.stat().st_size


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=5000)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args(argv)
    items = _items(a.samples)
    clock = WallClock(time.time_ns(), None)
    with tempfile.TemporaryDirectory() as tmp:
        res = {}
        for name, fn in (("mcap library (burnout's writer)", mcap_library),
                         ("foxglove-sdk MCAPWriter", foxglove_sdk)):
            p = Path(tmp) / f"{name.split()[0]}.mcap"
            t, size = timed(lambda fn=fn, p=p: fn(items, clock, p), a.repeats)
            res[name] = t
            print(f"{name:34s} {t / a.samples * 1e6:7.1f} us/sample  {size / 1e6:6.2f} MB")
    base, fox = res.values()
    print(f"ratio foxglove-sdk / mcap library: {fox / base:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
