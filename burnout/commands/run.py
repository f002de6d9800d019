"""`burnout run`: the emulator in real time (MAVLink, plain UDP, MCAP recording).

Argument parsing only; the loop is `telemetry.runner`.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path
from typing import TYPE_CHECKING

from burnout.commands.common import assignment, positive_float
from burnout.commands.simulate import resolve_scenario
from sim.errors import InputError, with_flags
from telemetry.links import DEFAULT_MAVLINK
from telemetry.pacing import check_paced_rate, parse_speed

if TYPE_CHECKING:
    from telemetry.faults import FaultAssignment
    from telemetry.run_config import RunConfig


def _speed(text: str) -> float | None:
    try:
        return parse_speed(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a speed factor > 0 or 'max', got {text!r}"
        ) from None


def _rate(text: str) -> tuple[str, float]:
    name, value = assignment(text)
    try:
        hz = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected MESSAGE=HZ, got {text!r}") from None
    if not hz >= 0:
        raise argparse.ArgumentTypeError(f"expected a rate >= 0 Hz, got {text!r}")
    return name.upper(), hz


def _faults(text: str) -> FaultAssignment:
    from telemetry.faults import FaultSpecError, parse_fault_option

    try:
        return parse_fault_option(text)
    except FaultSpecError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def sensor_presets() -> list[str]:
    """The packaged sensor presets (file names, read without importing the sensor models)."""
    import sim  # the package only: its data folder, not the models (scipy)

    folder = Path(sim.__file__).parent / "data" / "sensors"
    return sorted(p.stem for p in folder.glob("*.toml"))


def _streams_help() -> str:
    from telemetry.mavlink_streams import STREAMS

    def when(s) -> str:
        w = [n for n, on in (("--hil", s.hil_only), ("flight", s.flight_only)) if on]
        return f" ({', '.join(w)})" if w else ""

    return ", ".join(f"{s.name} {s.default_hz:g}{when(s)}" for s in STREAMS)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="run a scenario in real time as a MAVLink vehicle",
        description="Run a scenario in real time: MAVLink to ground stations, optional "
        "plain UDP, and an MCAP recording. Defaults: scenario 'normal' (6 s at 1000 Hz), "
        f"real time, {DEFAULT_MAVLINK}, recording under runs/.",
        epilog=f"Streams and default rates (Hz): {_streams_help()}; HEARTBEAT 1. "
        "'(flight)': only in a whole-flight run ('burnout run flight', a scenario with "
        "flight = true), which also sends HOME_POSITION (on connect and on request), the "
        "flight phase as HEARTBEAT custom_mode (0 pad .. 9 end, docs/flight.md) and a "
        "STATUSTEXT at each flight event; HIGHRES_IMU and HIL_SENSOR then carry the "
        "barometer and magnetometer too. A ground "
        "station's rate request (REQUEST_DATA_STREAM, SET_MESSAGE_INTERVAL) replaces them: "
        "use 'mavproxy.py --streamrate -1' to keep them. The status line counts as late a "
        "sample released more than a quarter period (at least 0.25 ms) after its deadline.",
    )
    p.add_argument("scenario", nargs="?", default="normal",
                   help="packaged scenario name or a scenario .toml file")
    p.add_argument("--vehicle", metavar="FILE", help="vehicle .toml file instead of the scenario's")
    p.add_argument("--duration", type=positive_float("a duration in seconds"), metavar="S")
    p.add_argument("--rate", type=positive_float("a sample rate in Hz"), metavar="HZ")
    p.add_argument("--speed", type=_speed, default=1.0, metavar="X|max",
                   help="simulated seconds per wall second (default 1), or max")
    p.add_argument("--mavlink", action="append", metavar="URL",
                   help=f"MAVLink endpoint, repeatable (default {DEFAULT_MAVLINK}): udpout:, "
                   "udpin:, tcpin:, tcp:HOST:PORT, serial:DEVICE:BAUD")
    p.add_argument("--no-mavlink", action="store_true", help="no MAVLink endpoint at all")
    p.add_argument("--mavlink-version", type=int, choices=(1, 2), default=2)
    p.add_argument("--stream", type=_rate, action="append", default=[], metavar="MESSAGE=HZ",
                   help="rate of one stream, e.g. ATTITUDE=100 (0 = off), repeatable; "
                   "streams and defaults below")
    p.add_argument("--udp", metavar="HOST:PORT", help="also send plain UDP datagrams")
    p.add_argument("--udp-format", choices=("binary", "json"), default="binary")
    rec = p.add_mutually_exclusive_group()
    rec.add_argument("--mcap", metavar="FILE",
                     help="recording file (default runs/DATE-SCENARIO.mcap)")
    rec.add_argument("--no-mcap", action="store_true", help="do not record")
    p.add_argument("--sensors", metavar="PRESET",
                   help=f"sensor preset: {', '.join(sensor_presets())} or a preset .toml "
                   "file (default: ideal sensors)")
    p.add_argument("--hil", action="store_true",
                   help="also send HIL_SENSOR and HIL_STATE_QUATERNION")
    p.add_argument("--sysid", type=int, default=1, metavar="N", help="MAVLink system id (1..255)")
    p.add_argument("--seed", type=int, metavar="N", help="random seed (default: the scenario's)")
    p.add_argument("--signing-key", metavar="FILE",
                   help="32-byte MAVLink 2 signing key: sign frames, refuse unsigned writes")
    p.add_argument("--linger", type=positive_float("a time in seconds"), metavar="S",
                   help="keep answering ground stations for S seconds after the end")
    p.add_argument("--set", type=assignment, action="append", default=[], metavar="FIELD=VALUE",
                   dest="overrides", help="override a scenario field (repeatable)")
    p.add_argument("--faults", type=_faults, action="append", default=[],
                   metavar="[ENDPOINT@]SPEC",
                   help="link faults, e.g. 'loss=0.05,latency=80ms,jitter=20ms' or "
                   "'udpout:127.0.0.1:14551@burst=0.1:8'; repeatable, one per endpoint "
                   "(README: link faults). Replaces the scenario's link_faults")
    p.add_argument("--sensor-faults", metavar="SPEC", default="",
                   help="sensor faults, e.g. 'gyro.z:stuck=0.1@2-4;accel:saturate=50@0-' "
                   "(docs/faults-sensors.md); added to the scenario's sensor_faults")
    p.add_argument("--realtime-priority", type=int, metavar="N",
                   help="run the real-time loop's thread at SCHED_FIFO priority N (1-99; "
                   "Linux, needs root or `ulimit -r` >= N): its deadlines then come before "
                   "every ordinary process on the machine")
    # Live viewing (telemetry/foxglove_live.py, telemetry/rerun_live.py)
    live = p.add_argument_group("live viewing")
    live.add_argument("--foxglove", nargs="?", const="", default=None, metavar="HOST:PORT",
                      help="serve the recorded channels live over the Foxglove WebSocket "
                      "protocol (default 127.0.0.1:8765, loopback only unless a host is "
                      "given); in Foxglove: Open connection, ws://127.0.0.1:8765")
    rr = live.add_mutually_exclusive_group()
    rr.add_argument("--rerun", action="store_true",
                    help="spawn a Rerun viewer and stream gyro and attitude to it")
    rr.add_argument("--rerun-connect", metavar="URL",
                    help="stream gyro and attitude to a running Rerun viewer, e.g. "
                    "rerun+http://127.0.0.1:9876/proxy")
    p.set_defaults(run=run, rigid=False)


def _signing_key(path: str | None) -> bytes | None:
    if path is None:
        return None
    try:
        key = Path(path).read_bytes()
    except OSError as exc:
        raise InputError(f"--signing-key: cannot read {path}: {exc.strerror}") from None
    if len(key) != 32:
        raise InputError(f"--signing-key: expected a file of exactly 32 bytes, {path} has "
                         f"{len(key)}")
    return key


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """The RunConfig the command line describes (raises InputError on bad values)."""
    from sim.scenario import read_scenario_file
    from telemetry.fault_spec import SCENARIO_FIELD, SCENARIO_KEYS, scenario_link_faults
    from telemetry.run_config import RunConfig, default_mcap_path

    if args.seed is not None:
        args.overrides = [*args.overrides, ("seed", str(args.seed))]
    # Link faults are the wire's: the scenario file's `link_faults` key (or
    # `--set link_faults=...`, as when it was a scenario field) is read here, not by sim.
    doc = read_scenario_file(args.scenario, claim=SCENARIO_KEYS)
    link_faults = scenario_link_faults(doc.claimed, str(args.scenario))
    if any(k == SCENARIO_FIELD for k, _ in args.overrides):
        link_faults = scenario_link_faults(
            {k: v for k, v in args.overrides if k == SCENARIO_FIELD}, "overrides")
        args.overrides = [(k, v) for k, v in args.overrides if k != SCENARIO_FIELD]
    sc = resolve_scenario(args, doc.scenario)
    try:
        check_paced_rate(sc.rate_hz, args.speed)
    except ValueError as exc:
        flag = "--rate" if args.rate is not None else f"{args.scenario}: field 'rate_hz'"
        raise InputError(f"{flag}: {with_flags(str(exc), FLAGS)}") from None
    if args.no_mavlink:
        mavlink: tuple[str, ...] = ()
    else:
        mavlink = tuple(args.mavlink or (DEFAULT_MAVLINK,))
    mcap = None if args.no_mcap else (args.mcap or default_mcap_path(sc))
    return RunConfig(
        scenario=sc, vehicle_file=args.vehicle, speed=args.speed, mavlink=mavlink,
        mavlink_version=args.mavlink_version, sysid=args.sysid, hil=args.hil,
        stream_rates=tuple(args.stream), signing_key=_signing_key(args.signing_key),
        udp=args.udp, udp_format=args.udp_format, mcap=mcap, sensors=args.sensors,
        linger_s=args.linger or 0.0, faults=tuple(args.faults),
        scenario_link_faults=link_faults,
        sensor_faults=args.sensor_faults,
        scenario_origin=str(args.scenario),
        foxglove=args.foxglove, rerun=args.rerun, rerun_connect=args.rerun_connect,
        realtime_priority=args.realtime_priority,
    )


# RunConfig field -> the flag that sets it, for the library's errors (RunConfigError)
# and the argument references in its messages (sim.errors.argument: "`speed=max`").
FLAGS = {"speed": "--speed",
         "udp": "--udp", "udp_format": "--udp-format", "mavlink_version": "--mavlink-version",
         "signing_key": "--signing-key", "sysid": "--sysid", "mavlink": "--mavlink",
         "stream_rates": "--stream", "mcap": "--mcap", "faults": "--faults",
         "foxglove": "--foxglove", "rerun": "--rerun", "rerun_connect": "--rerun-connect",
         "realtime_priority": "--realtime-priority"}


def run(args: argparse.Namespace) -> int:
    from telemetry.run_config import describe
    from telemetry.runner import Runner

    stop = getattr(args, "stop", None)
    previous: dict = {}
    if stop is None:  # called without burnout.cli.main: handle the signals here
        stop = threading.Event()

        def on_interrupt(_sig, _frame) -> None:
            # The first Ctrl-C or SIGTERM ends the run between two samples, like the end
            # of the scenario: every sample sent is recorded and the MCAP file is
            # finalised. A second one is the user insisting: KeyboardInterrupt (still
            # finalised).
            if stop.is_set():
                raise KeyboardInterrupt
            stop.set()

        previous = {sig: signal.signal(sig, on_interrupt)
                    for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        config = config_from_args(args)
        if stop.is_set():
            # Ctrl-C while starting, before any link or file is open: nothing to finalise.
            print("burnout: interrupted before the run started", file=sys.stderr)
            return 130
        try:
            runner = Runner(config)
        except InputError as exc:  # RunConfigError and the outputs' errors name fields
            raise exc.renamed(FLAGS) from None
        print(f"burnout: {with_flags(runner.start_line(), FLAGS)}", file=sys.stderr, flush=True)
        # A signal from here on ends the run at once and finalises the recording.
        summary = runner.run(stop)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    for line in describe(summary):
        print(f"burnout: {line}", file=sys.stderr)
    return 0
