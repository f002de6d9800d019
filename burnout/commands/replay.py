"""`burnout replay`: read a recorded flight gyro trace, align it with a simulation, compare.

Prints what was read and chosen, the alignment and a metrics table (one row per flight
and axis for several recordings); writes the overlay to an .rrd (Rerun), a PNG
(matplotlib) and the metrics as JSON on request. Without --sim/--scenario the recorded
trace is shown alone with its own metrics. --vary draws a band of simulations.
"""

from __future__ import annotations

import argparse
import signal
from pathlib import Path

from burnout.commands.common import positive_float
from sim.errors import InputError, with_flags

# Flight channels drawn by default when a recording has them: Altus Metrum exports
# height and speed (the axial accelerometer is read as axial_accel_m_s2), burnout
# simulate flight's alt_msl_m, speed_m_s and axial_specific_force_m_s2.
FLIGHT_CHANNELS = ("height", "speed", "velocity", "axial_accel_m_s2", "alt_msl_m",
                   "speed_m_s", "axial_specific_force_m_s2")

# The replay library's argument names (the origins of its InputErrors) -> the flags that
# carry them: `replay.load.load_recording`/`remap_axes`/`load_simulation`,
# `replay.session.align` (`how`), `replay.band.simulate_band` (`runs`). `burnout play`
# reads recordings through the same functions.
# The same table writes the argument references in the library's hints and warnings
# (sim.errors.argument: "`how=event`") as flags ("--align event").
FLAGS = {"fmt": "--format", "columns": "--columns", "imu": "--imu", "axes": "--axes",
         "simulation": "--sim", "how": "--align", "runs": "--runs", "seed": "--seed",
         "vary": "--vary"}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="compare recorded flight gyro traces with a simulation",
                       description="Read recorded gyro traces (CSV, CATS, Altus Metrum, "
                       ".tlog, DataFlash .bin, ULog, MCAP), align each with a simulation and "
                       "report per-axis metrics; optionally write a Rerun .rrd, a PNG, JSON.")
    p.add_argument("recorded", metavar="RECORDED", nargs="+",
                   help="recorded log file(s): several are each aligned on the same event and "
                        "overlaid")
    p.add_argument("--format", choices=("csv", "cats", "altus", "tlog", "bin", "ulog", "mcap"),
                   help="file format (default: from the suffix and CSV header)")
    p.add_argument("--columns", metavar="MAP",
                   help="generic CSV column map, e.g. t=time,gx=wx:deg_s,gy=wy:deg_s,gz=wz:deg_s")
    p.add_argument("--imu", metavar="ID",
                   help="which IMU/source: CATS id (IMU0), MAVLink message, ULog topic[:instance] "
                        "or MCAP topic")
    p.add_argument("--axes", metavar="MAP",
                   help="recorded axes into the simulation's body frame (x along the thrust), "
                        "e.g. x=-y,y=x,z=z for a CATS board mounted with y along the rocket")
    p.add_argument("--channels", metavar="NAMES",
                   help="further numeric columns/fields to draw as time series, comma-separated "
                        "(e.g. height,pressure for an Altus export; default: the flight's "
                        "height, speed and axial acceleration where the log has them)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--sim", metavar="FILE", help="simulation to compare with (.npz, .csv, .mcap)")
    src.add_argument("--scenario", metavar="NAME", help="run this scenario to compare with")
    p.add_argument("--sensors", metavar="PRESET", help="with --scenario: simulate the instruments")
    p.add_argument("--vary", metavar="FIELD=DIST", action="append", default=[],
                   help="with --scenario: draw this field (as burnout sweep --vary) in --runs "
                        "simulations and draw their 5-95 %% band; repeatable")
    p.add_argument("--runs", type=int, default=16, metavar="N",
                   help="simulations for the --vary band (default 16)")
    p.add_argument("--seed", type=int, default=0, metavar="N",
                   help="seed of the --vary draws (default 0)")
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
    p.add_argument("--json", metavar="OUT.json",
                   help="write the metrics as JSON (a list, one per recording, for several)")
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
    try:
        return _replay(args)
    except InputError as exc:
        raise exc.renamed(FLAGS) from None


def _replay(args: argparse.Namespace) -> int:
    from replay.flight_compare import RECORDED_CHANNELS, flight_trace
    from replay.load import load_recording, load_simulation, remap_axes, simulate_scenario
    from replay.session import compare_flight, flights_table, parse_offset, unique_labels

    for flag, value, suffix in (("--rrd", args.rrd, ".rrd"), ("--png", args.png, ".png"),
                                ("--json", args.json, ".json")):
        _check_suffix(flag, value, suffix)
    if args.align not in ("auto", "event"):
        parse_offset(args.align)  # a bad offset fails before any file is read
    if args.vary and not args.scenario:
        raise InputError("--vary: needs --scenario (the scenario whose fields are drawn)")
    channels = tuple(c.strip() for c in (args.channels or "").split(",") if c.strip())
    # Without --channels: the flight's altitude, speed and acceleration where the log has
    # them (issue 14 item 5), drawn beside the gyro traces on the same alignment.
    # The flight comparison's channels are read whatever is drawn (replay.flight_compare).
    wanted = tuple(dict.fromkeys((*(channels or FLIGHT_CHANNELS), *RECORDED_CHANNELS)))
    labels = unique_labels(args.recorded)
    recs = []
    for path, label in zip(args.recorded, labels, strict=True):
        rec = load_recording(path, args.format, args.columns, args.imu, wanted)
        if args.axes:
            rec = remap_axes(rec, args.axes)
        _describe(path, rec)
        recs.append((label, rec))
    if not channels:
        channels = tuple(c for c in FLIGHT_CHANNELS if any(c in rec.channels for _, rec in recs))
    for c in channels:
        if not any(c in rec.channels for _, rec in recs):
            raise InputError(f"--channels: no recording has {c!r} ({recs[0][0]} has: "
                             f"{', '.join(recs[0][1].channels)[:300]})")
    sim = None
    if args.sim:
        sim = load_simulation(args.sim)
    elif args.scenario:
        from sim.scenario import load_scenario

        # A flight scenario is flown whole (sim.flight): its altitude, climb rate and
        # axial acceleration are then compared beside the gyro traces.
        sim = (flight_trace(args.scenario, args.sensors) if load_scenario(args.scenario).flight
               else simulate_scenario(args.scenario, args.sensors))
    band = None
    if args.vary:
        from replay.band import simulate_band

        band = simulate_band(args.scenario, args.vary, args.runs, args.seed)
        print(f"band: 5-95 % of {band.runs} simulations ({band.label})")
    flights = [compare_flight(label, rec, sim, args.align, max_lag_s=args.max_lag,
                              threshold=args.threshold, band=band) for label, rec in recs]
    for fl in flights:
        a = fl.alignment
        pre = f"{fl.label}: " if len(flights) > 1 else ""
        print(f"{pre}alignment: {a.method}, offset {a.offset_s:+.4f} s, confidence "
              f"{a.confidence:.3f}{'; ' + a.detail if a.detail else ''}")
        for w in fl.warnings[len(_reader_warnings(fl)):]:
            print(f"{pre}warning: {with_flags(w, FLAGS)}")
    if len(flights) == 1:
        print(flights[0].metrics.table())
    else:
        print(flights_table(flights))
    for fl in flights:
        if fl.flight_metrics is not None:
            print((f"{fl.label}: " if len(flights) > 1 else "") + fl.flight_metrics.table())
    if args.json:
        import json

        text = (_metrics_json(flights[0]) if len(flights) == 1 else
                "[\n" + ",\n".join(_metrics_json(fl) for fl in flights) + "\n]")
        json.loads(text)  # a list of the same objects, valid JSON
        _write(args.json, lambda p: Path(p).write_text(text + "\n"))
    if (args.serve or args.spawn) and not args.rrd:
        import tempfile

        args.rrd = str(Path(tempfile.mkdtemp(prefix="burnout-replay-")) / "overlay.rrd")
    title = (f"{', '.join(labels)} vs {args.sim or args.scenario or 'nothing'}")
    if args.rrd:
        from replay.overlay import write_rrd

        data = _overlay_data(flights, band, channels, title)
        _write(args.rrd, lambda p: write_rrd(data, p))
    if args.png:
        from replay.figures import comparison_figure

        _write(args.png, lambda p: comparison_figure(flights, band, p, title))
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


def _metrics_json(fl) -> str:
    """The flight's metrics as JSON, with the whole-flight comparison under "flight"."""
    import json

    text = fl.metrics.to_json()
    if fl.flight_metrics is None:
        return text
    obj = json.loads(text)
    obj["flight"] = fl.flight_metrics.as_dict()
    return json.dumps(obj, indent=2, sort_keys=True)


def _reader_warnings(fl) -> list[str]:
    from replay.common import warnings_of

    return warnings_of(fl.source)


def _describe(path: str, rec) -> None:
    """What was read and chosen, then the reader's and the plausibility warnings."""
    from replay.common import warnings_of

    meta = rec.metadata
    print(f"recorded: {path} ({meta.get('format')}"
          f"{', ' + meta['imu'] if 'imu' in meta else ''}): {len(rec)} samples, "
          f"{rec.t_s[0]:.3f} .. {rec.t_s[-1]:.3f} s"
          + (f" from {meta['time_origin_utc']}" if "time_origin_utc" in meta else ""))
    if meta.get("choice"):
        print(f"  used: {with_flags(meta['choice'], FLAGS)}")
    for w in warnings_of(rec):
        print(f"warning: {with_flags(w, FLAGS)}")


def _overlay_data(flights, band, channels: tuple[str, ...], title: str):
    """The Rerun overlay's data: the first flight in full, the others as overlays."""
    import numpy as np

    from replay.common import phases_of
    from replay.metrics import coning_envelope, dominant_frequency, spectrogram
    from replay.overlay import OtherFlight, OverlayData

    def gyro(tr) -> dict:
        return {a: tr.channels[f"gyro_{a}_rad_s"] for a in "xyz"
                if f"gyro_{a}_rad_s" in tr.channels}

    first = flights[0]
    t = first.t_s
    recd = gyro(first.recorded)
    simd = gyro(first.simulated) if first.simulated is not None else None
    env_r, unit = coning_envelope(first.recorded, angle=False)  # recorded gyros give rates
    env_s = coning_envelope(first.simulated, angle=False)[0] if simd is not None else None
    spectrum = {f"recorded/{a}": dominant_frequency(t, v) for a, v in recd.items()}
    if simd:
        spectrum.update({f"simulated/{a}": dominant_frequency(t, v) for a, v in simd.items()})
    grams = {f"recorded/{a}": spectrogram(first.source.t_s + first.alignment.offset_s,
                                          first.source.channels[f"gyro_{a}_rad_s"])
             for a in recd}
    phases = [(tp + first.alignment.offset_s, name) for tp, name in phases_of(first.source)]
    others = tuple(OtherFlight(fl.label, fl.t_s, gyro(fl.recorded),
                               gyro(fl.simulated) if fl.simulated is not None else None,
                               coning_envelope(fl.recorded, angle=False)[0])
                   for fl in flights[1:])
    chans = {f"{fl.label}/{c}" if len(flights) > 1 else c:
             (fl.source.t_s + fl.alignment.offset_s, fl.source.channels[c])
             for fl in flights for c in channels if c in fl.source.channels}
    text = "\n\n".join(fl.metrics.report() + ("\n" + fl.flight_metrics.table()
                                               if fl.flight_metrics is not None else "")
                       for fl in flights)
    flight: dict = {}
    if first.flight_simulated:
        from replay.overlay import entity_name

        for fl in flights:
            who = "recorded" if len(flights) == 1 else entity_name(fl.label)
            flight.update({f"{who}/{q}": v for q, v in fl.flight_recorded.items()})
        flight.update({f"simulated/{q}": v for q, v in first.flight_simulated.items()})
        m = first.flight_metrics
        if m is not None:
            for who, t_ap, alt in (("recorded", m.t_apogee_recorded_s, m.apogee_recorded_m),
                                   ("simulated", m.t_apogee_simulated_s, m.apogee_simulated_m)):
                if np.isfinite(t_ap):
                    phases.append((t_ap, f"apogee ({who}) {alt:.0f} m above the pad"))
        phases.sort()
    band_t = (band.t_s, band.lo, band.hi, band.label) if band is not None else None
    return OverlayData(t, recd, simd, env_r, env_s, unit, first.metrics.envelope_threshold,
                       spectrum, phases, text, title, first.label, others, band_t, grams,
                       chans, flight)


def _write(path: str, fn) -> None:
    try:
        fn(path)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror}") from None
    print(f"wrote {path}")


