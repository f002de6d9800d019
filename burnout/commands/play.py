"""`burnout play`: re-emit a recorded run's MAVLink frames with their original timing.

Argument parsing only; the playback is `telemetry.playback` (a gyro log of another format
is turned into frames by `replay.load.recorded_frames`).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from burnout.commands.run import _speed
from sim.errors import InputError
from telemetry.links import DEFAULT_MAVLINK


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "play", help="re-emit a recording's MAVLink frames at their original timing",
        description="Play a burnout MCAP (its raw MAVLink frames, byte for byte) or a .tlog "
                    "back onto MAVLink endpoints, on the same pacer as 'burnout run'.")
    p.add_argument("log", metavar="LOG",
                   help="a .mcap written by 'burnout run' or a .tlog (their frames, byte for "
                        "byte), or a gyro log of any format 'burnout replay' reads (sent as "
                        "HIGHRES_IMU and heartbeats)")
    p.add_argument("--format", choices=("csv", "cats", "altus", "bin", "ulog"),
                   help="read LOG as this gyro-log format (default: by its name)")
    p.add_argument("--columns", metavar="MAP", help="generic CSV column map (see burnout replay)")
    p.add_argument("--imu", metavar="ID", help="IMU id / message / topic (see burnout replay)")
    p.add_argument("--axes", metavar="MAP", help="axis remap, e.g. x=y,y=z,z=x")
    p.add_argument("--mavlink", action="append", metavar="URL",
                   help=f"endpoint (repeatable; default {DEFAULT_MAVLINK})")
    p.add_argument("--speed", type=_speed, default=1.0, metavar="X|max",
                   help="recorded seconds per wall second (default 1), or max")
    p.add_argument("--loop", action="store_true", help="start again at the end (Ctrl-C stops)")
    p.add_argument("--start", type=float, metavar="S", help="seconds after the first frame")
    p.add_argument("--end", type=float, metavar="S", help="seconds after the first frame")
    p.add_argument("--resequence", action="store_true",
                   help="renumber the frames' sequence numbers (per system and component) "
                        "for recordings made before burnout numbered them; CRCs recomputed")
    p.add_argument("--all-systems", action="store_true",
                   help="also play frames a ground station sent (system id 255, a GCS "
                        "heartbeat, component 190), which a .tlog holds; left out by default")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from telemetry.links import open_link, parse_endpoint
    from telemetry.playback import load_frames, play, resequence_frames, select, vehicle_frames

    if args.start is not None and args.end is not None and args.end < args.start:
        raise InputError(f"--end: expected a time after --start ({args.start}), got {args.end}")
    suffix = args.log.lower().rsplit(".", 1)[-1]
    if args.format is None and suffix in ("mcap", "tlog"):
        frames, note = load_frames(args.log)
    else:
        from burnout.commands.replay import FLAGS
        from replay.load import recorded_frames

        try:
            frames, note = recorded_frames(args.log, args.format, args.columns, args.imu,
                                           args.axes), ""
        except InputError as exc:
            raise exc.renamed(FLAGS) from None
    if note:
        print(f"burnout: warning: {note}", file=sys.stderr)
    if not args.all_systems:
        frames, left_out = vehicle_frames(frames)
        if left_out:
            print(f"burnout: {left_out} frames sent by a ground station left out "
                  "(--all-systems plays them)", file=sys.stderr)
        if not frames:
            raise InputError(f"{args.log}: every frame was sent by a ground station "
                             "(--all-systems plays them)")
    if args.resequence:
        frames, unknown = resequence_frames(frames)
        if unknown:
            print(f"burnout: warning: {unknown} frames of message ids unknown to the common "
                  "dialect kept their sequence numbers", file=sys.stderr)
    chosen = select(frames, args.start, args.end)
    links = []
    try:
        for url in args.mavlink or [DEFAULT_MAVLINK]:
            try:
                links.append(open_link(parse_endpoint(url)))
            except ValueError as exc:
                raise InputError(f"--mavlink {url}: {exc}") from None
        stop = threading.Event()
        previous = signal.signal(signal.SIGTERM, lambda _sig, _frame: stop.set())
        try:
            stats = play(chosen, links, speed=args.speed, loop=args.loop, stop=stop)
        except KeyboardInterrupt:
            print("burnout: playback interrupted", file=sys.stderr)
            return 130
        finally:
            signal.signal(signal.SIGTERM, previous)
    finally:
        for link in links:
            link.close()
    print(f"burnout: played {stats.frames} frames x {stats.passes} pass(es): {stats.sent} sent, "
          f"{stats.failed} not sent, {stats.late} late (max {stats.max_lateness_s * 1e3:.2f} ms)",
          file=sys.stderr)
    return 0
