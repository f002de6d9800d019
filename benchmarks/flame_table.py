"""Where the time per sample goes, from a py-spy raw (collapsed) profile of the loop.

    py-spy record --nonblocking --subprocesses --threads -r 1000 -f raw -o prof.txt -- \
        python benchmarks/bench_pacing.py --duration 12 --only paced
    python benchmarks/flame_table.py prof.txt --samples 12001 --rate 1000

Each profile sample is 1/rate s of one thread's CPU (py-spy leaves idle threads out:
sleeps and blocking waits cost nothing here). A stack is put in the first category
whose function it contains, searched from the root, so a category is inclusive of what
it calls. Microseconds per emitted sample = profile samples / rate / loop samples.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter

# (category, function names: the frame text starts with one of them), in priority order.
CATEGORIES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("pacer: spin / wait", ("Pacer.wait", "Pacer.wait_chunk")),
    ("stepping (model, worker thread)", ("_worker",)),
    ("instruments (sensors, yaw trace, faults)", ("InstrumentSuite.measure",)),
    ("stepping (model, loop thread)", ("Stepper.advance", "Stepper.peek", "Stepper.observe")),
    ("instruments: per-sample hand-out", ("InstrumentedStepper.advance",
                                          "InstrumentedStepper.first", "ChunkFeed")),
    ("attitude", ("attitude_of",)),
    ("MAVLink: encode messages", ("StreamEncoder.encode", "MAVLink.attitude_encode",
                                  "MAVLink.highres_imu_encode")),
    ("MAVLink: pack frames (seq, CRC)", ("Sequencer.pack_for",)),
    ("MAVLink: send (sockets)", ("FaultyLink.send",)),
    ("MAVLink: schedule / other", ("MavlinkVehicle.on_sample", "SampleSender")),
    ("MCAP: hand-off in the loop", ("McapRecorder.sample", "McapRecorder.frame",
                                    "PendingEvents.frame")),
    ("MCAP: sender thread (pickle, pipe)", ("McapRecorder._send_loop",)),
    ("MCAP: writer process (JSON encode)", ("Encoder.encode", "Encoder.chunk")),
    ("MCAP: writer process (mcap writer, zstd)", ("_Writer.item", "_writer_main")),
    ("plain UDP", ("UdpSender.send",)),
    ("service (links polled, requests)", ("MavlinkVehicle.service",)),
    ("status line", ("Runner._status",)),
    ("run loop itself", ("Runner.run",)),
)


def categorise(path: str, samples: int, rate_hz: float) -> list[tuple[str, float, int]]:
    counts: Counter[str] = Counter()
    with open(path) as f:
        for line in f:
            stack, _, n = line.rstrip("\n").rpartition(" ")
            frames = stack.split(";")
            cat = "other (start-up, imports, GC)"
            for name, funcs in CATEGORIES:
                if any(fr.startswith(funcs) for fr in frames):
                    cat = name
                    break
            counts[cat] += int(n)
    out = [(c, n / rate_hz / samples * 1e6, n) for c, n in counts.items()]
    return sorted(out, key=lambda r: -r[1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("profile")
    ap.add_argument("--samples", type=int, required=True, help="samples the loop emitted")
    ap.add_argument("--rate", type=float, default=1000.0, help="py-spy sampling rate, Hz")
    a = ap.parse_args(argv)
    rows = categorise(a.profile, a.samples, a.rate)
    total = sum(r[1] for r in rows)
    print("| where | us per sample | share |\n|---|---|---|")
    for cat, us, _n in rows:
        print(f"| {cat} | {us:.1f} | {100 * us / total:.0f} % |")
    print(f"| **total CPU** | **{total:.1f}** | |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
