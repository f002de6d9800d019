"""Where the time per sample goes, from a py-spy raw (collapsed) profile of the loop.

    py-spy record --subprocesses --threads -r 250 -f raw -o prof.txt -- \
        python benchmarks/bench_pacing.py --duration 12 --only paced --rate 1000
    python benchmarks/flame_table.py prof.txt --samples 12001 --rate 250

Each profile sample is 1/rate s of one thread's CPU. py-spy leaves idle threads out
(sleeps and blocking waits cost nothing here) when it may pause the process to sample
it; with --nonblocking it cannot tell, and counts sleeping threads as busy. A thread
waking from the pacer's sleep (waiting for the GIL) shows on the sleep's line: its own
row. Any other stack is put in the first category whose function it contains, searched
from the root, so a category is inclusive of what it calls. Microseconds per emitted
sample = profile samples / rate / loop samples.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

# (category, function names: the frame text starts with one of them), in priority order.
CATEGORIES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("pacer: spin", ("Pacer.wait", "Pacer._poll_fds")),
    ("stepping (model, worker thread)", ("_worker",)),
    ("next chunk in the slack: instruments", ("InstrumentedStepper._measure_chunk",)),
    ("next chunk in the slack: model", ("LookAheadBuffer.work",)),
    ("instruments (sensors, yaw trace, faults)", ("InstrumentSuite.measure",)),
    ("stepping (model, loop thread)", ("Stepper.advance", "Stepper.peek", "Stepper.observe")),
    ("instruments: per-sample hand-out", ("InstrumentedStepper.advance",
                                          "InstrumentedStepper.first", "ChunkFeed")),
    ("attitude", ("attitude_of",)),
    ("MAVLink: encode messages", ("StreamEncoder.encode", "StreamEncoder.fields",
                                  "MAVLink.attitude_encode",
                                  "MAVLink.highres_imu_encode")),
    ("MAVLink: pack frames (seq, CRC)", ("Sequencer.pack_for", "Sequencer.pack_fields_for")),
    ("MAVLink: send (sockets)", ("FaultyLink.send",)),
    ("MAVLink: schedule / other", ("MavlinkVehicle.on_sample", "SampleSender")),
    ("MCAP: hand-off in the loop", ("McapRecorder.sample", "McapRecorder.frame",
                                    "PendingEvents.frame")),
    ("MCAP: sender thread (pickle, pipe)", ("McapRecorder._send_loop",)),
    ("MCAP: hand-over from the loop (pickle, socket)", ("McapRecorder.pump",)),
    ("MCAP: writer process (JSON encode)", ("Encoder.encode", "Encoder.chunk")),
    ("MCAP: writer process (mcap writer, zstd)", ("_Writer.item", "_writer_main",
                                                  "McapWriter")),
    ("plain UDP", ("UdpSender.send",)),
    ("service (links polled, requests)", ("MavlinkVehicle.service",)),
    ("status line", ("Runner._status",)),
    ("run loop itself", ("Runner.run",)),
)


IDLE_LEAVES = ("Condition.wait", "_PollLikeSelector.select", "Connection._poll")


def _source_line(root: Path, frame: str) -> str:
    """The source text of a frame 'func (path:line)' under `root` ('' if not found)."""
    where = frame.rpartition(" (")[2].rstrip(")")
    file, _, line = where.rpartition(":")
    try:
        return (root / file).read_text().splitlines()[int(line) - 1]
    except (OSError, ValueError, IndexError):
        return ""


def categorise(path: str, samples: int, rate_hz: float,
               root: Path = Path(".")) -> list[tuple[str, float, int]]:
    counts: Counter[str] = Counter()
    with open(path) as f:
        for line in f:
            stack, _, n = line.rstrip("\n").rpartition(" ")
            frames = stack.split(";")
            leaf = frames[-1]
            if leaf.startswith(IDLE_LEAVES):
                continue  # a thread blocked in a wait (not CPU)
            cat = "other (start-up, imports, GC)"
            if leaf.startswith(("Pacer.wait", "Pacer._poll_fds")) and any(
                    call in _source_line(root, leaf) for call in ("_sleep(", "select.select(")):
                counts["pacer: the sleep call, waking, the GIL"] += int(n)
                continue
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
    ap.add_argument("--rate", type=float, default=250.0, help="py-spy sampling rate, Hz")
    ap.add_argument("--root", type=Path, default=Path("."),
                    help="the source tree that was profiled (to read the sleep's line)")
    a = ap.parse_args(argv)
    rows = categorise(a.profile, a.samples, a.rate, a.root)
    total = sum(r[1] for r in rows)
    print("| where | us per sample | share |\n|---|---|---|")
    for cat, us, _n in rows:
        print(f"| {cat} | {us:.1f} | {100 * us / total:.0f} % |")
    print(f"| **total CPU** | **{total:.1f}** | |")
    run = sum(us for cat, us, _n in rows if not cat.startswith("other"))
    print(f"| **per-sample work (total without start-up)** | **{run:.1f}** | |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
