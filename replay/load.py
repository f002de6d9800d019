"""One entry point for recorded files (format by flag or file name) and simulated traces."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.errors import InputError
from telemetry.trace import Trace

FORMATS = ("csv", "cats", "altus", "tlog", "bin", "ulog", "mcap")


def guess_format(path: str | Path) -> str:
    """The format of `path` from its suffix (and, for .csv, its header line)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        from replay.csv_reader import sniff

        return sniff(path)
    table = {".tlog": "tlog", ".bin": "bin", ".ulg": "ulog", ".mcap": "mcap"}
    if suffix not in table:
        raise InputError(f"{path}: unknown file type {suffix!r} (give `fmt="
                         f"{'|'.join(FORMATS)}`)")
    return table[suffix]


def load_recording(path: str | Path, fmt: str | None = None, columns: str | None = None,
                   imu: str | None = None, channels: tuple[str, ...] = ()) -> Trace:
    """The gyro trace of a recorded file. `imu` picks a CATS IMU id, a MAVLink message,
    a ULog topic or an MCAP topic; the default is the first (CATS) or best source.
    The trace's metadata says what was chosen and why (``choice``) and carries the
    reader's and the plausibility checks' warnings (`replay.plausibility`). `channels`
    names further numeric columns or fields to keep (CSV columns are read for them
    where the file has them; the caller checks which it got)."""
    from replay.common import GYRO, add_warnings
    from replay.plausibility import check

    trace = _read_recording(path, fmt, columns, imu, tuple(channels))
    if not any(c in trace.channels for c in GYRO):
        cands = trace.metadata.get("candidates")
        raise InputError(f"{path}: no gyro channel (expected {', '.join(GYRO)}; found "
                         f"{', '.join(trace.channels) or 'none'}"
                         f"{'; candidates: ' + cands if cands else ''})")
    add_warnings(trace, check(trace))
    return trace


def _read_recording(path: str | Path, fmt: str | None, columns: str | None,
                    imu: str | None, extra: tuple[str, ...] = ()) -> Trace:
    if not Path(path).is_file():
        raise InputError(f"{path}: no such file")
    fmt = fmt or ("csv" if columns else guess_format(path))
    if fmt not in FORMATS:
        raise InputError(f"expected one of {', '.join(FORMATS)}, got {fmt!r}", origin="fmt")
    if fmt == "cats":
        from replay.csv_reader import read_cats

        traces = read_cats(path, extra)
        key = imu or next(iter(traces))
        if key not in traces:
            raise InputError(f"{path}: no IMU {key!r} (IMUs: {', '.join(traces)})")
        cands = ", ".join(f"{k} ({len(v)} samples)" for k, v in traces.items())
        traces[key].metadata.update(
            candidates=cands, choice=f"IMU {key} ({'`imu`' if imu else 'the first in the file'}"
                                     f"; IMUs: {cands}), columns Gx, Gy, Gz, Ax, Ay, Az")
        return traces[key]
    if fmt == "altus":
        from replay.csv_reader import read_altus

        return read_altus(path, extra)
    if fmt == "csv":
        from replay.csv_reader import read_generic

        return read_generic(path, columns, extra)
    if fmt == "tlog":
        from replay.mavlink_reader import read_tlog

        return read_tlog(path, imu)
    if fmt == "bin":
        from replay.mavlink_reader import read_dataflash

        return read_dataflash(path, imu)
    if fmt == "ulog":
        from replay.ulog_reader import read_ulog

        topic, _, inst = (imu or "").partition(":")  # --imu sensor_gyro:1 picks instance 1
        if inst and not inst.isdigit():
            raise InputError(f"expected TOPIC or TOPIC:INSTANCE, got {imu!r}", origin="imu")
        return read_ulog(path, topic or None, int(inst) if inst else None)
    from replay.mcap_reader import read_mcap

    traces = read_mcap(path)
    key = imu or ("/imu/gyro" if "/imu/gyro" in traces else next(
        (k for k, v in traces.items() if "gyro_x_rad_s" in v.channels), next(iter(traces))))
    if key not in traces:
        raise InputError(f"{path}: no topic {key!r} (topics: {', '.join(traces)})")
    tr = traces[key]
    gyro_topics = [k for k, v in traces.items() if "gyro_x_rad_s" in v.channels]
    why = ("`imu`" if imu else "burnout's /imu/gyro" if key == "/imu/gyro"
           else "first topic with gyro_x_rad_s" if key in gyro_topics else "first topic")
    tr.metadata.update(candidates=", ".join(f"{k} ({len(v)} samples)" for k, v in traces.items()),
                       choice=f"topic {key} ({why}; time from {tr.metadata.get('time_field')})")
    if "/imu/accel" in traces and key == "/imu/gyro":  # burnout's recorder: merge the accel
        from replay.align import resample

        acc = resample(traces["/imu/accel"], tr.t_s)
        tr.channels.update({k: v for k, v in acc.channels.items() if k.startswith("accel_")})
    return tr


def remap_axes(trace: Trace, axes: str) -> Trace:
    """Gyro and accel axes renamed into the simulation's body frame (x along the thrust):
    `axes` like ``x=-y,y=x,z=z`` says which recorded axis (with sign) feeds each one
    (InputError with origin ``"axes"`` if it does not parse)."""
    mapping: dict[str, tuple[str, float]] = {}
    for item in filter(None, (s.strip() for s in axes.split(","))):
        dst, sep, src = item.partition("=")
        dst, src = dst.strip(), src.strip()
        sign = -1.0 if src.startswith("-") else 1.0
        src = src.lstrip("+-")
        if not sep or dst not in ("x", "y", "z") or src not in ("x", "y", "z"):
            raise InputError(f"expected AXIS=[-]AXIS with axes x, y, z, got {item!r}",
                             origin="axes")
        mapping[dst] = (src, sign)
    ch = dict(trace.channels)
    for kind, unit in (("gyro", "rad_s"), ("accel", "m_s2")):
        old = {a: trace.channels.get(f"{kind}_{a}_{unit}") for a in "xyz"}
        for dst, (src, sign) in mapping.items():
            recorded = old[src]
            if recorded is not None:
                ch[f"{kind}_{dst}_{unit}"] = sign * recorded
    meta = dict(trace.metadata, axes=axes)
    return Trace(trace.t_s, ch, {}, meta)


def simulated_gyro(trace: Trace) -> Trace:
    """A simulation trace with the shared names: gyro_* from the instrument columns when
    present; else what ideal instruments at the vehicle's stations read (the rigid body
    rates plus the bending rate at the gyro, the specific force at the accelerometer),
    which is what `burnout run` records without --sensors; else the true body rates."""
    ch = dict(trace.channels)
    if "gyro_x_rad_s" not in ch:
        ch.update(_ideal_instruments(trace))
    for ax in "xyz":
        if f"gyro_{ax}_rad_s" not in ch and f"body_rate_{ax}_rad_s" in ch:
            ch[f"gyro_{ax}_rad_s"] = ch[f"body_rate_{ax}_rad_s"]
        if f"accel_{ax}_m_s2" not in ch and f"specific_force_{ax}_m_s2" in ch:
            ch[f"accel_{ax}_m_s2"] = ch[f"specific_force_{ax}_m_s2"]
    return Trace(trace.t_s, ch, {}, dict(trace.metadata))


def _ideal_instruments(trace: Trace) -> dict[str, np.ndarray]:
    """gyro_* and accel_* of ideal instruments, when the trace holds every observed field."""
    import json

    from sim.instruments import InstrumentSuite, accel_position_m
    from sim.model import Observation
    from sim.vehicle import load_vehicle

    cols = {"t_s": trace.t_s, **trace.channels}
    if not all(n in cols for n in Observation.names()):
        return {}
    obs = Observation(**{n: np.asarray(cols[n], dtype=float) for n in Observation.names()})
    try:
        vehicle_name = json.loads(trace.metadata.get("scenario", "{}")).get("vehicle", "nitehawk9")
        vehicle = load_vehicle(trace.metadata.get("vehicle_file") or vehicle_name)
    except (InputError, ValueError):
        return {}
    # Ideal instruments of the one pipeline (sim.instruments), at the vehicle's stations.
    readings = InstrumentSuite(accel_position_m=accel_position_m(vehicle)).measure(obs)
    return {k: v for k, v in readings.columns().items() if k != "yaw_gyro_rad"}


def load_simulation(simulation: str | Path) -> Trace:
    """A `burnout simulate` output (.npz or .csv) or a burnout MCAP recording. A file that
    is missing or unreadable is an InputError with origin ``"simulation"``."""
    p = Path(simulation)
    if not p.is_file():
        raise InputError(f"{p}: no such file", origin="simulation")
    suffix = p.suffix.lower()
    if suffix == ".npz":
        from telemetry.npz_log import read_npz

        try:
            return simulated_gyro(read_npz(p))
        except (ValueError, OSError) as exc:
            raise InputError(f"{p}: {exc}", origin="simulation") from None
    if suffix == ".csv":
        from telemetry.csv_log import read_csv

        try:
            return simulated_gyro(read_csv(p))
        except ValueError as exc:
            raise InputError(str(exc), origin="simulation") from None
    if suffix == ".mcap":
        return load_recording(p, "mcap")
    raise InputError(f"expected a .npz, .csv or .mcap file, got {p.name!r}",
                     origin="simulation")


def simulate_scenario(name: str, sensors: str | None = None, seed: int | None = None) -> Trace:
    """Run a packaged scenario (or .toml) and return its gyro trace, with instruments
    from the `sensors` preset if given, and the scenario's sensor faults (on ideal
    instruments without a preset), as `burnout simulate` and `burnout run` give them."""
    import dataclasses
    import json

    from sim.instruments import build_instruments
    from sim.scenario import load_scenario
    from sim.simulation import simulate
    from sim.vehicle import load_vehicle
    from telemetry.fault_spec import SCENARIO_KEYS

    sc = load_scenario(name, claim=SCENARIO_KEYS)  # link_faults: the wire's, not ours
    if seed is not None:
        sc = sc.with_overrides({"seed": seed})
    vehicle = load_vehicle(sc.vehicle)
    if sc.two_body:  # the payload on its joint, as `burnout simulate` and `run` give it
        from sim.twobody_stepper import two_body_flight

        obs = two_body_flight(vehicle, sc)[1]
    else:
        obs = simulate(sc, vehicle=vehicle).observation
    cols = obs.columns()
    meta = {"scenario": json.dumps(dataclasses.asdict(sc), sort_keys=True),
            "source": f"scenario {sc.name}", "generator": "replay.load.simulate_scenario"}
    if sensors or sc.sensor_faults.strip():
        cols.update(build_instruments(vehicle, sc, sensors).measure(obs).columns())
        meta["sensors"] = sensors or "ideal"
    return simulated_gyro(Trace.from_columns(cols, meta))


def recorded_frames(path: str | Path, fmt: str | None = None, columns: str | None = None,
                    imu: str | None = None, axes: str | None = None) -> list:
    """A recorded gyro trace of any readable format as MAVLink frames for `burnout play`
    (HIGHRES_IMU per sample, heartbeats at 1 Hz), timed as recorded."""
    from telemetry.mavlink_vehicle import imu_trace_frames
    from telemetry.playback import Frame

    trace = load_recording(path, fmt, columns, imu)
    if axes:
        trace = remap_axes(trace, axes)
    ch = trace.channels
    gyro = np.column_stack([ch[f"gyro_{a}_rad_s"] for a in "xyz"])
    accel = (np.column_stack([ch[f"accel_{a}_m_s2"] for a in "xyz"])
             if all(f"accel_{a}_m_s2" in ch for a in "xyz") else None)
    return [Frame(t, data) for t, data in imu_trace_frames(trace.t_s, gyro, accel)]
