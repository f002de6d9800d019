"""`burnout simulate`: run a scenario as fast as possible and write or plot the result."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING

from burnout.commands.common import assignment, positive_float
from sim.errors import InputError
from sim.scenario import Scenario, load_scenario
from telemetry.fault_spec import SCENARIO_KEYS

if TYPE_CHECKING:
    from telemetry.trace import Trace


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="run a scenario as fast as possible (no pacing)",
        description="Integrate a scenario from burnout and write its samples. "
        "Defaults: scenario 'normal', its duration (6 s) and rate (1000 Hz).",
    )
    p.add_argument(
        "scenario",
        nargs="?",
        default="normal",
        help="packaged scenario name (see 'burnout scenarios') or a scenario .toml file",
    )
    p.add_argument("--vehicle", metavar="FILE", help="vehicle .toml file instead of the scenario's")
    p.add_argument("--duration", type=positive_float("a duration in seconds"), metavar="S")
    p.add_argument("--rate", type=positive_float("a sample rate in Hz"), metavar="HZ")
    p.add_argument("--rigid", action="store_true", help="switch the elastic part off")
    p.add_argument("--integrator", choices=("exact", "structured"), default="exact",
                   help="exact (default): the real-time path's arithmetic, the same numbers "
                        "as `burnout run` bit for bit; structured: the same Magnus steps in "
                        "the block structure of their maps, compiled (numba), about 10x faster "
                        "for the elastic model once compiled, equal to rounding (1e-11 of "
                        "each state's scale)")
    p.add_argument(
        "--set",
        type=assignment,
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        dest="overrides",
        help="override a scenario field (repeatable)",
    )
    p.add_argument("--sensors", metavar="PRESET",
                   help="add instrument columns from a sensor preset (paper-1970s, mems-typical, "
                        "or a preset .toml file); a scenario with sensor_faults gets ideal "
                        "instrument columns with its faults without it")
    p.add_argument("--seed", type=int, metavar="N",
                   help="seed of the sensor noise (default: the scenario's seed)")
    p.add_argument("--out", metavar="FILE", help="write samples to FILE (.csv or .npz)")
    p.add_argument("--plot", metavar="FILE.png", help="draw the yaw trace to a PNG")
    p.set_defaults(run=run)


OUTPUT_SUFFIXES = (".csv", ".npz")


def write_output(trace: Trace, path: str) -> None:
    """Write `trace` in the format its file name's suffix names (OUTPUT_SUFFIXES)."""
    if Path(path).suffix.lower() == ".csv":
        from telemetry.csv_log import write_csv

        write_csv(trace, path)
    else:
        from telemetry.npz_log import write_npz

        write_npz(trace, path)


def resolve_scenario(args: argparse.Namespace, base: Scenario | None = None) -> Scenario:
    """The scenario the arguments describe, overrides applied and validated: `base`, or
    the file `args.scenario` names (its keys for other layers, such as the wire's
    link_faults, are left to the commands that use them)."""
    sc = base if base is not None else load_scenario(args.scenario, claim=SCENARIO_KEYS)
    overrides: dict[str, str | float | bool] = dict(args.overrides)
    if args.duration is not None:
        overrides["duration_s"] = args.duration
    if args.rate is not None:
        overrides["rate_hz"] = args.rate
    if args.rigid:
        overrides["rigid"] = True
    if args.seed is not None:
        overrides["seed"] = args.seed
    return sc.with_overrides(overrides) if overrides else sc


def run(args: argparse.Namespace) -> int:
    # Imported here, and each only on the path that needs it: the command line starts
    # without scipy (burnout --help, scenarios), and a run imports no more than its
    # output needs (numba only for two bodies, scipy.signal only with instruments, the
    # trajectory's solvers only for a whole flight): docs/benchmarks.md, "simulate".
    import numpy as np

    from sim.analysis import oscillation_frequency_hz
    from sim.vehicle import load_vehicle
    from telemetry.trace import Trace

    checks = (("--out", args.out, OUTPUT_SUFFIXES), ("--plot", args.plot, (".png",)))
    for flag, value, suffixes in checks:
        if value is not None and Path(value).suffix.lower() not in suffixes:
            raise InputError(
                f"{flag}: expected a file name ending in {' or '.join(suffixes)}, got {value!r}"
            )
    sc = resolve_scenario(args)
    vehicle = load_vehicle(args.vehicle or sc.vehicle)
    flight = None
    if sc.flight:  # the whole flight from the pad (issue 14): trajectory columns too
        from sim.flight import simulate_flight

        flight = simulate_flight(sc, vehicle)
        obs = flight.observation
    elif sc.two_body:  # the payload on its joint (sim.twobody): the gyros' body's samples
        from sim.model import build_model
        from sim.twobody_stepper import two_body_flight

        two_body_run, obs = two_body_flight(vehicle, sc)
        # For the vacuum time only: the coefficients (f1, f2 and the scales) do not depend
        # on the elastic part, so the rigid model gives them without the beam's modes.
        model = build_model(vehicle, dataclasses.replace(sc, rigid=True))
    else:
        from sim.simulation import simulate

        result = simulate(sc, vehicle=vehicle, method=args.integrator)
        obs, model = result.observation, result.model
    metadata = {
        "scenario": json.dumps(dataclasses.asdict(sc), sort_keys=True),
        "vehicle": vehicle.name,
        "vehicle_file": vehicle.source_file,
        "generator": "burnout simulate",
    }
    columns = obs.columns() if flight is None else flight.columns()
    if flight is not None:  # what `burnout replay --sim --align event` aligns on
        metadata["burnout_s"] = repr(flight.burnout_s)
    if args.sensors or sc.sensor_faults.strip():
        from sim.instruments import accel_position_m, build_instruments

        # The one instrument pipeline, as `burnout run` and `burnout replay --scenario`
        # use it: the preset (or ideal sensors) at the vehicle's stations, seeded with the
        # scenario's seed, with the scenario's sensor faults.
        columns.update(build_instruments(vehicle, sc, args.sensors).measure(obs).columns())
        metadata.update(sensors=args.sensors or "ideal", seed=str(sc.seed),
                        accel_position_m=json.dumps(accel_position_m(vehicle)),
                        sensor_faults=sc.sensor_faults)
        if flight is not None and args.sensors:  # barometer, GPS, magnetometer
            from sim.flight_instruments import measure_flight

            fr = measure_flight(flight, np.random.default_rng([sc.seed, 14]))
            columns.update(fr.columns(obs.t_s))
            metadata.update(flight_sensors="ms5611, cocom-generic, lis3mdl")
    trace = Trace.from_columns(columns, metadata)
    i_peak = int(np.argmax(obs.total_angle_deg))
    print(
        f"scenario {sc.name} ({sc.figure or 'custom'}): {sc.duration_s:g} s at {sc.rate_hz:g} Hz, "
        f"{len(trace)} samples"
    )
    print(
        f"peak total angle {obs.total_angle_deg[i_peak]:.3f} deg at {obs.t_s[i_peak]:.3f} s; "
        f"final {obs.total_angle_deg[-1]:.3f} deg"
    )
    if flight is not None:
        from sim.flight import flight_summary

        print(flight_summary(flight))
    elif sc.duration_s >= 2.5:
        f = oscillation_frequency_hz(obs.t_s, obs.yaw_rad, 2.0)
        print(f"yaw oscillation frequency at 2.0 s: {f:.3f} Hz")
    if flight is None:  # the exo cone of the burnout window (a flight starts at the pad)
        from sim.coning import exo_cone_of, predict_vacuum_s

        t_vac = predict_vacuum_s(lambda t: model.coefficients(t).stiffness_n_m_rad,
                                 lambda t: model.coefficients(t).damping_n_m_s_rad)
        print(exo_cone_of(obs, vehicle.ixx_kg_m2, vehicle.iyy_kg_m2, t_vac).summary())
    if sc.two_body and flight is None:
        from sim.twobody import instrument_body

        print(two_body_run.summary(instrument_body(vehicle), t_vac))
    if args.out:
        try:
            write_output(trace, args.out)
        except OSError as exc:
            raise InputError(f"--out: cannot write {args.out}: {exc.strerror}") from None
        print(f"wrote {args.out}")
    if args.plot:
        from replay.figures import yaw_trace_figure

        try:
            yaw_trace_figure({sc.name: trace}, args.plot, f"{sc.name} ({sc.figure or 'custom'})")
        except OSError as exc:
            raise InputError(f"--plot: cannot write {args.plot}: {exc.strerror}") from None
        print(f"wrote {args.plot}")
    return 0
