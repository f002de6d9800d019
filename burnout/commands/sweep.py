"""`burnout sweep`: Monte Carlo dispersion of a scenario; how many runs cone past 5 deg."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
from pathlib import Path

from burnout.commands.common import positive_float
from sim.errors import InputError, with_flags


def _int(what: str, minimum: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {what} (an integer), got {text!r}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"expected {what} >= {minimum}, got {text!r}")
        return v

    return parse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="Monte Carlo dispersion: the fraction of runs above the 5 deg coning spec",
        description="Run a scenario N times with fields drawn from distributions "
        "(--vary FIELD=normal(m,sd)|uniform(lo,hi)|lognormal(mu,sigma)|[a,b,...]|bernoulli(p)) "
        "and summarise the exo-atmospheric cone against the +-5 deg specification. "
        "Varying a launch field (launch_elevation_deg, thrust_scale, wind_east_m_s, ...) or "
        "sweeping a flight scenario flies each run's own trajectory and adds its metrics. "
        "See docs/sweep.md.",
    )
    p.add_argument("scenario", help="packaged scenario name or a scenario .toml file")
    p.add_argument("--n", type=_int("a number of runs", 1), required=True, metavar="N",
                   help="number of runs")
    p.add_argument("--vary", action="append", default=[], metavar="FIELD=DIST",
                   help="distribution of a scenario field (repeatable)")
    p.add_argument("--correlate", action="append", default=[], metavar="A,B=RHO",
                   help="correlate two varied fields (Gaussian copula; repeatable)")
    p.add_argument("--seed", type=_int("a seed", 0), metavar="N",
                   help="seed of the draws (default: the scenario's seed)")
    p.add_argument("--duration", type=positive_float("a duration in seconds"), metavar="S",
                   help="run duration (default: long enough to reach vacuum, "
                        "sweep.metrics.vacuum_duration_s of the scenario)")
    p.add_argument("--rate", type=positive_float("a sample rate in Hz"), metavar="HZ",
                   help="sample rate (default 200 Hz: the metrics need no more)")
    p.add_argument("--out", metavar="FILE",
                   help="results .csv or .parquet (resumed if it holds the same sweep; "
                        "default: a temporary file, removed at the end)")
    p.add_argument("--plot", metavar="FILE.png", help="histogram and top-parameter scatter")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="dask scheduler (tcp://HOST:8786); default: a local cluster, "
                            "one worker process per core")
    where.add_argument("--in-process", action="store_true", help="run without dask")
    p.add_argument("--chunk", type=_int("a number of runs per task", 1), metavar="RUNS",
                   help="runs per task (default: sweep.cluster.DEFAULT_CHUNK_RUNS, "
                        "256; a trajectory sweep sweep.trajectory.TRAJECTORY_CHUNK_RUNS, 1024)")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    p.set_defaults(run=run)


DEFAULT_RATE_HZ = 200.0
WINDOW_DEFAULT_S = 6.0  # a flight scenario's burnout window before the vacuum default


def run(args: argparse.Namespace) -> int:
    # Imported here: the command line starts without scipy and dask (burnout --help).
    from sim.scenario import load_scenario
    from sim.vehicle import load_vehicle
    from sweep.cluster import DEFAULT_CHUNK_RUNS, run_sweep
    from sweep.report import summary_table, sweep_figure
    from sweep.spec import Origins, make_spec
    from sweep.stats import summarize
    from sweep.storage import SUFFIXES
    from telemetry.fault_spec import SCENARIO_KEYS

    # The library names its inputs by parameter; the command line by flag.
    flags = Origins(n="--n", seed="--seed", vary="--vary", correlate="--correlate",
                    duration_s="--duration", rate_hz="--rate", out="--out", chunk="--chunk",
                    scheduler="--scheduler")

    if args.out is not None and Path(args.out).suffix.lower() not in SUFFIXES:
        raise InputError(f"--out: expected a file name ending in .csv or .parquet, "
                         f"got {args.out!r}")
    if args.plot is not None and Path(args.plot).suffix.lower() != ".png":
        raise InputError(f"--plot: expected a file name ending in .png, got {args.plot!r}")
    sc = load_scenario(args.scenario, claim=SCENARIO_KEYS)  # link_faults: run's, not ours
    # A flight scenario is swept by its burnout window, each run on its own trajectory
    # (sweep.trajectory): its duration from the pad is not the window's.
    flight = sc.flight
    if flight:
        sc = sc.with_overrides({"flight": False, "duration_s": WINDOW_DEFAULT_S})
    overrides: dict[str, str | float | int | bool] = {"rate_hz": args.rate or DEFAULT_RATE_HZ}
    if args.duration is not None:
        overrides["duration_s"] = args.duration
    base = sc.with_overrides(overrides)
    if args.duration is None:
        # The spec is about the exo cone: by default run until the base scenario's
        # restoring and damping have gone (vacuum) and a few seconds past it.
        from sim.model import build_model
        from sweep.metrics import vacuum_duration_s

        probe = base
        if base.aero_source == "trajectory":
            # Tables from the trajectory over a long horizon, not extrapolated from 6 s.
            probe = base.with_overrides({"duration_s": max(base.duration_s, 120.0)})
        need = vacuum_duration_s(build_model(load_vehicle(base.vehicle), probe))
        if need > base.duration_s:
            base = base.with_overrides({"duration_s": need})
    seed = sc.seed if args.seed is None else args.seed
    spec = make_spec(base, args.vary, args.n, seed, args.scenario, args.correlate, flags,
                     trajectory=True if flight else None)
    if args.chunk is None:
        from sweep.trajectory import TRAJECTORY_CHUNK_RUNS

        args.chunk = TRAJECTORY_CHUNK_RUNS if spec.trajectory else DEFAULT_CHUNK_RUNS
    vehicle = load_vehicle(base.vehicle)
    tmpdir = None
    out = args.out
    if out is None:
        tmpdir = tempfile.TemporaryDirectory(prefix="burnout-sweep-")
        out = os.path.join(tmpdir.name, "results.csv")
    try:
        outcome = run_sweep(spec, vehicle, out, chunk=args.chunk, scheduler=args.scheduler,
                            in_process=args.in_process,
                            progress=None if args.quiet else sys.stderr)
    finally:
        if tmpdir is not None:
            tmpdir.cleanup()
    summary = summarize(outcome.results)
    if outcome.skipped:
        print(f"resumed {args.out}: {outcome.skipped} runs already there, "
              f"{outcome.computed} computed")
    # The report names the sweep's inputs as the library does ("`duration_s`"): as flags here.
    print(with_flags(summary_table(spec.definition(), summary), dataclasses.asdict(flags)))
    if spec.trajectory:
        from sweep.trajectory import summary_lines

        print("\n".join(summary_lines(outcome.results)))
    if args.out:
        print(f"wrote {args.out}")
    if args.plot:
        try:
            sweep_figure(outcome.results, summary, args.plot,
                         f"{args.scenario}: {summary.n} runs")
        except OSError as exc:
            raise InputError(f"--plot: cannot write {args.plot}: {exc.strerror}") from None
        print(f"wrote {args.plot}")
    return 0
