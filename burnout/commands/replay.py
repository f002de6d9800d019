"""`burnout replay`: read a recorded flight gyro trace, align it with a simulation, compare.

Prints the alignment and a metrics table; writes the overlay to an .rrd (Rerun), a PNG
(matplotlib) and the metrics as JSON on request. Without --sim/--scenario the recorded
trace is shown alone with its own metrics.
"""

from __future__ import annotations

import argparse
import math
import signal
from pathlib import Path

from burnout.commands.common import positive_float
from sim.errors import InputError

LOW_CONFIDENCE = 0.3  # below this the correlation peak is hardly above chance for noisy logs


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="compare a recorded flight gyro trace with a simulation",
                       description="Read a recorded gyro trace (CSV, CATS, Altus Metrum, "
                       ".tlog, DataFlash .bin, ULog, MCAP), align it with a simulation and "
                       "report per-axis metrics; optionally write a Rerun .rrd, a PNG, JSON.")
    p.add_argument("recorded", metavar="RECORDED", help="recorded log file")
    p.add_argument("--format", choices=("csv", "cats", "altus", "tlog", "bin", "ulog", "mcap"),
                   help="file format (default: from the suffix and CSV header)")
    p.add_argument("--columns", metavar="MAP",
                   help="generic CSV column map, e.g. t=time,gx=wx:deg_s,gy=wy:deg_s,gz=wz:deg_s")
    p.add_argument("--imu", metavar="ID",
                   help="which IMU/source: CATS id (IMU0), MAVLink message, ULog or MCAP topic")
    p.add_argument("--axes", metavar="MAP",
                   help="recorded axes into the simulation's body frame (x along the thrust), "
                        "e.g. x=-y,y=x,z=z for a CATS board mounted with y along the rocket")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--sim", metavar="FILE", help="simulation to compare with (.npz, .csv, .mcap)")
    src.add_argument("--scenario", metavar="NAME", help="run this scenario to compare with")
    p.add_argument("--sensors", metavar="PRESET", help="with --scenario: simulate the instruments")
    p.add_argument("--align", default="auto", metavar="auto|event|OFFSET_S",
                   help="auto (cross-correlation), event (burnout), or an offset in s added to "
                        "the recorded times (default auto)")
    p.add_argument("--max-lag", type=positive_float("a lag in seconds"), metavar="S",
                   help="with --align auto: search offsets within +-S s")
    p.add_argument("--threshold", type=float, metavar="X",
                   help="envelope threshold (deg for angle traces, rad/s for rates; default 5 deg"
                        " or 5 deg/s)")
    p.add_argument("--rrd", metavar="OUT.rrd", help="write the Rerun overlay")
    p.add_argument("--png", metavar="OUT.png", help="draw the overlay with matplotlib")
    p.add_argument("--json", metavar="OUT.json", help="write the metrics as JSON")
    p.add_argument("--spawn", action="store_true", help="open the overlay in the Rerun viewer")
    p.add_argument("--serve", action="store_true",
                   help="serve the overlay to the web viewer on 127.0.0.1 until Ctrl-C")
    p.add_argument("--web-port", type=int, default=9090, metavar="PORT",
                   help="web viewer port with --serve (default 9090)")
    p.add_argument("--grpc-port", type=int, default=9876, metavar="PORT",
                   help="recording (gRPC) port with --serve (default 9876)")
    p.set_defaults(run=run)


def _check_suffix(flag: str, value: str | None, suffix: str) -> None:
    if value is not None and Path(value).suffix.lower() != suffix:
        raise InputError(f"{flag}: expected a file name ending in {suffix}, got {value!r}")


def run(args: argparse.Namespace) -> int:
    from replay.align import Alignment, align_auto, align_event, common_time_base, resample
    from replay.common import phases_of, warnings_of
    from replay.load import load_recording, load_simulation, remap_axes, simulate_scenario
    from replay.metrics import compare, coning_envelope, dominant_frequency

    for flag, value, suffix in (("--rrd", args.rrd, ".rrd"), ("--png", args.png, ".png"),
                                ("--json", args.json, ".json")):
        _check_suffix(flag, value, suffix)
    rec = load_recording(args.recorded, args.format, args.columns, args.imu)
    if args.axes:
        rec = remap_axes(rec, args.axes)
    print(f"recorded: {args.recorded} ({rec.metadata.get('format')}"
          f"{', ' + rec.metadata['imu'] if 'imu' in rec.metadata else ''}): {len(rec)} samples, "
          f"{rec.t_s[0]:.3f} .. {rec.t_s[-1]:.3f} s")
    for w in warnings_of(rec):
        print(f"warning: {w}")
    sim = None
    if args.sim:
        sim = load_simulation(args.sim)
    elif args.scenario:
        sim = simulate_scenario(args.scenario, args.sensors)
    if sim is None:
        alignment = Alignment(0.0, "none", 1.0, "no simulation")
        if args.align not in ("auto", "event"):
            alignment = Alignment(_offset(args.align), "manual", 1.0)
        t = rec.t_s + alignment.offset_s
        rec_c = resample(rec, t, alignment.offset_s)
        sim_c = None
    else:
        if args.align == "auto":
            alignment = align_auto(rec, sim, max_lag_s=args.max_lag)
        elif args.align == "event":
            alignment = align_event(rec, sim)
        else:
            alignment = Alignment(_offset(args.align), "manual", 1.0)
        t = common_time_base(rec, sim, alignment.offset_s)
        rec_c = resample(rec, t, alignment.offset_s)
        sim_c = resample(sim, t)
    print(f"alignment: {alignment.method}, offset {alignment.offset_s:+.4f} s, confidence "
          f"{alignment.confidence:.3f}{'; ' + alignment.detail if alignment.detail else ''}")
    if alignment.method == "auto" and alignment.confidence < LOW_CONFIDENCE:
        print(f"warning: low alignment confidence ({alignment.confidence:.2f} < "
              f"{LOW_CONFIDENCE}): the traces share little shape; try --align event or an offset")
    metrics = compare(rec_c, sim_c, threshold=args.threshold,
                      alignment={"method": alignment.method, "offset_s": alignment.offset_s,
                                 "confidence": alignment.confidence,
                                 "detail": alignment.detail})
    print(metrics.table())
    if args.json:
        _write(args.json, lambda p: Path(p).write_text(metrics.to_json() + "\n"))
    if (args.serve or args.spawn) and not args.rrd:
        import tempfile

        args.rrd = str(Path(tempfile.mkdtemp(prefix="burnout-replay-")) / "overlay.rrd")
    if args.rrd or args.png:
        axes = ("x", "y", "z")
        recd = {a: rec_c.channels[f"gyro_{a}_rad_s"] for a in axes
                if f"gyro_{a}_rad_s" in rec_c.channels}
        simd = ({a: sim_c.channels[f"gyro_{a}_rad_s"] for a in axes
                 if f"gyro_{a}_rad_s" in sim_c.channels} if sim_c is not None else None)
        angle = False  # a recorded gyro gives rates: compare rate envelopes
        env_r, unit = coning_envelope(rec_c, angle=angle)
        env_s = coning_envelope(sim_c, angle=angle)[0] if sim_c is not None else None
        spectrum = {f"recorded/{a}": dominant_frequency(t, v) for a, v in recd.items()}
        if simd:
            spectrum.update({f"simulated/{a}": dominant_frequency(t, v) for a, v in simd.items()})
        phases = [(tp + alignment.offset_s, name) for tp, name in phases_of(rec)]
        title = f"{Path(args.recorded).name} vs {args.sim or args.scenario or 'nothing'}"
        if args.rrd:
            from replay.overlay import OverlayData, write_rrd

            data = OverlayData(t, recd, simd, env_r, env_s, unit, metrics.envelope_threshold,
                               spectrum, phases, metrics.table(), title)
            _write(args.rrd, lambda p: write_rrd(data, p))
        if args.png:
            from replay.figures import overlay_figure

            _write(args.png, lambda p: overlay_figure(
                t, recd, simd, (env_r, env_s, unit, metrics.envelope_threshold), spectrum,
                phases, p, title))
    if args.spawn:
        from replay.overlay import spawn_viewer

        spawn_viewer(args.rrd)
    if args.serve:
        from replay.overlay import serve_rrd, stop_server, web_viewer_url

        server = serve_rrd(args.rrd, args.web_port, args.grpc_port)
        print(f"serving {args.rrd}: open {web_viewer_url(args.web_port, args.grpc_port)} "
              "(Ctrl-C stops)", flush=True)

        def on_term(_sig: int, _frame: object) -> None:
            raise KeyboardInterrupt  # leave the wait below and stop the server group

        previous = signal.signal(signal.SIGTERM, on_term)
        try:
            server.wait()
        except KeyboardInterrupt:
            pass
        finally:
            stop_server(server)
            signal.signal(signal.SIGTERM, previous)
    return 0


def _offset(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"--align: expected auto, event or an offset in seconds, got {text!r}"
                         ) from None
    if not math.isfinite(v):
        raise InputError(f"--align: offset must be finite, got {text!r}")
    return v


def _write(path: str, fn) -> None:
    try:
        fn(path)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror}") from None
    print(f"wrote {path}")


