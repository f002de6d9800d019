"""Altitude, speed and acceleration of a recorded flight beside the simulated whole flight
(issue 14 item 5): the channels on the compared time base and the flight's metrics.

Which recorded channel stands for what (the first one the log has):

- altitude above the pad, m: ``height`` (Altus Metrum's export; the CATS flight export's
  name too, in a CSV that also has the gyro columns), ``alt_agl_m``, or ``alt_msl_m``
  less its first sample (a `burnout simulate` output, which starts on the pad);
- speed, m/s: ``speed`` (Altus) or ``velocity`` (CATS): the flight computers' filtered
  *vertical* velocity, so the simulated counterpart is the climb rate (``vel_up_m_s``),
  not the speed along the path (the two differ by the sine of the flight-path angle:
  under 1 % for a near-vertical boost, all of it at apogee); ``vel_up_m_s`` itself;
- acceleration along the axis, m/s^2: ``axial_accel_m_s2`` (Altus ``acceleration``),
  ``axial_specific_force_m_s2``, or the body x accelerometer (``accel_x_m_s2``, after
  ``--axes`` has put x along the thrust).

The simulated side is the whole flight of a ``flight = true`` scenario (`sim.flight`):
altitude above the pad, climb rate and the specific force along the body axis (what
its accelerometer reads) on its run times. The
recorded channels take the gyro alignment's offset, so both sides are on the
simulation's time base and the events (liftoff, burnout, apogee) line up as the gyro
traces do. Metrics: apogee (the highest altitude sample) and its time, maximum climb
rate and maximum axial acceleration, recorded minus simulated.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

from telemetry.trace import Trace

Array = NDArray[np.float64]

QUANTITIES = ("altitude", "speed", "accel")
UNITS = {"altitude": "m", "speed": "m/s", "accel": "m/s^2"}
_RECORDED = {"altitude": ("height", "alt_agl_m", "alt_msl_m"),
             "speed": ("speed", "velocity", "vel_up_m_s"),
             "accel": ("axial_accel_m_s2", "acceleration", "axial_specific_force_m_s2",
                       "accel_x_m_s2")}
# The channels recordings may have, for the readers to keep (`load_recording` channels).
RECORDED_CHANNELS = tuple(dict.fromkeys(c for cs in _RECORDED.values() for c in cs))


def _finite(t: Array, y: Array) -> tuple[Array, Array]:
    ok = np.isfinite(t) & np.isfinite(y)
    return t[ok], y[ok]


def flight_channels(trace: Trace, offset_s: float = 0.0) -> dict[str, tuple[Array, Array]]:
    """quantity -> (times on the simulation's time base = t + offset_s, values), for the
    quantities `trace` has (see the module docstring for the names taken)."""
    out: dict[str, tuple[Array, Array]] = {}
    t = np.asarray(trace.t_s, dtype=float) + offset_s
    for q, names in _RECORDED.items():
        name = next((n for n in names if n in trace.channels), None)
        if name is None:
            continue
        y = np.asarray(trace.channels[name], dtype=float)
        if name == "alt_msl_m":
            ok = np.nonzero(np.isfinite(y))[0]
            if ok.size == 0:
                continue
            y = y - y[ok[0]]
        tt, yy = _finite(t, y)
        if tt.size:
            out[q] = (tt, yy)
    return out


def simulated_channels(trace: Trace) -> dict[str, tuple[Array, Array]]:
    """The simulated flight's altitude above the pad, climb rate and axial specific force
    (empty for a simulation without a trajectory, e.g. a paper scenario)."""
    ch = trace.channels
    if "alt_msl_m" not in ch:
        return {}
    names = ("alt_msl_m", "vel_up_m_s")
    picked = {k: ch[k] for k in names if k in ch}
    # What the accelerometer along the body axis reads (the attitude's specific force,
    # the body resolved: tail first on the way down it reads the drag as positive), else
    # the trajectory's along its point-mass axis.
    accel = ch.get("specific_force_x_m_s2", ch.get("axial_specific_force_m_s2"))
    if accel is not None:
        picked["axial_specific_force_m_s2"] = accel
    return flight_channels(Trace(trace.t_s, picked))


@dataclass(frozen=True)
class FlightMetrics:
    """Recorded against simulated (SI; NaN where a side lacks the quantity). Times on the
    simulation's time base (s, after the alignment)."""

    apogee_recorded_m: float
    apogee_simulated_m: float
    apogee_error_m: float
    t_apogee_recorded_s: float
    t_apogee_simulated_s: float
    t_apogee_error_s: float
    max_speed_recorded_m_s: float
    max_speed_simulated_m_s: float
    max_speed_error_m_s: float
    max_accel_recorded_m_s2: float
    max_accel_simulated_m_s2: float
    max_accel_error_m_s2: float
    recorded_has: tuple[str, ...]
    window_s: tuple[float, float] | None = None  # the recording's span, simulation base

    def as_dict(self) -> dict[str, object]:
        """For JSON (NaN as None)."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}

    def table(self) -> str:
        """Three lines: apogee and its time, climb rate, axial acceleration."""
        def f(v: float, fmt: str) -> str:
            return "-" if not math.isfinite(v) else format(v, fmt)

        missing = [q for q in QUANTITIES if q not in self.recorded_has]
        note = (f" (the recording has no {', '.join(missing)})" if missing else "")
        span = ("" if self.window_s is None else
                f"; simulated side over the recording's {self.window_s[0]:.2f} .. "
                f"{self.window_s[1]:.2f} s")
        return "\n".join([
            f"flight{note}{span}:",
            f"  apogee above the pad: recorded {f(self.apogee_recorded_m, '.1f')} m at "
            f"{f(self.t_apogee_recorded_s, '.2f')} s, simulated "
            f"{f(self.apogee_simulated_m, '.1f')} m at {f(self.t_apogee_simulated_s, '.2f')} s;"
            f" error {f(self.apogee_error_m, '+.1f')} m, {f(self.t_apogee_error_s, '+.3f')} s",
            f"  max climb rate: recorded {f(self.max_speed_recorded_m_s, '.1f')} m/s, "
            f"simulated {f(self.max_speed_simulated_m_s, '.1f')} m/s; error "
            f"{f(self.max_speed_error_m_s, '+.1f')} m/s",
            f"  max axial acceleration: recorded {f(self.max_accel_recorded_m_s2, '.1f')} "
            f"m/s^2, simulated {f(self.max_accel_simulated_m_s2, '.1f')} m/s^2; error "
            f"{f(self.max_accel_error_m_s2, '+.1f')} m/s^2"])


def _peak(ch: dict[str, tuple[Array, Array]], q: str) -> tuple[float, float]:
    """(max value, its time) of quantity q, NaN if absent."""
    if q not in ch:
        return math.nan, math.nan
    t, y = ch[q]
    i = int(np.argmax(y))
    return float(y[i]), float(t[i])


def compare_channels(recorded: dict[str, tuple[Array, Array]],
                     simulated: dict[str, tuple[Array, Array]],
                     window_s: tuple[float, float] | None = None) -> FlightMetrics:
    """The metrics of two sets of `flight_channels`; the simulated side is cut to the
    recorded one's time span (`window_s`, simulation time base) so that a recording of
    the first seconds is not measured against the whole flight's apogee."""
    if window_s is not None:
        lo, hi = window_s
        simulated = {q: (t[(t >= lo) & (t <= hi)], y[(t >= lo) & (t <= hi)])
                     for q, (t, y) in simulated.items()}
        simulated = {q: v for q, v in simulated.items() if v[0].size}
    ar, tr = _peak(recorded, "altitude")
    as_, ts = _peak(simulated, "altitude")
    vr, _ = _peak(recorded, "speed")
    vs, _ = _peak(simulated, "speed")
    gr, _ = _peak(recorded, "accel")
    gs, _ = _peak(simulated, "accel")
    return FlightMetrics(ar, as_, ar - as_, tr, ts, tr - ts, vr, vs, vr - vs, gr, gs,
                         gr - gs, tuple(q for q in QUANTITIES if q in recorded), window_s)


def recorded_span(channels: dict[str, tuple[Array, Array]]) -> tuple[float, float] | None:
    """The time span (simulation time base) the recorded flight channels cover."""
    if not channels:
        return None
    return (min(float(t[0]) for t, _ in channels.values()),
            max(float(t[-1]) for t, _ in channels.values()))


def flight_trace(scenario: str, sensors: str | None = None, seed: int | None = None) -> Trace:
    """The whole flight of a ``flight = true`` scenario as a simulation trace: the
    attitude columns (with the ideal or `sensors` instruments' gyro and accel, as
    `replay.load.simulate_scenario` gives them) and the trajectory's columns, on run
    times (s from the start of the pad hold)."""
    import dataclasses
    import json

    from replay.load import simulated_gyro
    from sim.flight import simulate_flight
    from sim.instruments import build_instruments
    from sim.scenario import load_scenario
    from sim.vehicle import load_vehicle

    sc = load_scenario(scenario)
    if seed is not None:
        sc = sc.with_overrides({"seed": seed})
    vehicle = load_vehicle(sc.vehicle)
    run = simulate_flight(sc, vehicle)
    cols = {"t_s": run.observation.t_s, **run.columns()}
    meta = {"scenario": json.dumps(dataclasses.asdict(sc), sort_keys=True),
            "source": f"scenario {sc.name} (whole flight)",
            "generator": "replay.flight_compare.flight_trace", "vehicle": vehicle.name,
            "vehicle_file": vehicle.source_file, "burnout_s": repr(run.burnout_s)}
    if sensors or sc.sensor_faults.strip():
        cols.update(build_instruments(vehicle, sc, sensors).measure(run.observation).columns())
        meta["sensors"] = sensors or "ideal"
    return simulated_gyro(Trace.from_columns(cols, meta))
