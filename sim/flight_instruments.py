"""The flight instruments on a whole flight: barometer, GPS and magnetometer readings on
the run's samples, beside the IMU of `sim.instruments`.

Each instrument keeps its own rate: the barometer converts at its rate and holds, the
GPS reports at its epochs (held here between fixes, with `gps_updated` marking a new
one), the magnetometer is read at every sample. Every random draw comes from the
Generator given, split into one independent stream per instrument.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.flight import FlightSolution
from sim.sensors.barometer import Barometer, BaroReadings
from sim.sensors.gps import Gps, GpsReadings
from sim.sensors.magnetometer import Magnetometer, field_enu

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FlightReadings:
    """Barometer readings on the run's samples, GPS fixes at their epochs, magnetometer
    readings (n, 3) T in the body frame on the run's samples."""

    barometer: BaroReadings
    gps: GpsReadings
    magnetometer_t: Array

    def columns(self, t_s: Array) -> dict[str, Array]:
        """Per-sample columns on `t_s` (the GPS fix held from its epoch on)."""
        out = dict(self.barometer.columns())
        g = self.gps
        idx = np.searchsorted(g.t_s, t_s, side="right") - 1
        has = idx >= 0
        safe = np.where(has, idx, 0)
        for name in ("lat_deg", "lon_deg", "alt_msl_m", "vel_north_m_s", "vel_east_m_s",
                     "vel_down_m_s"):
            out[f"gps_{name}"] = np.where(has, getattr(g, name)[safe], np.nan)
        out["gps_fix_type"] = np.where(has & g.valid[safe], 3.0, 0.0)
        new = np.zeros(t_s.size, dtype=bool)
        new[1:] = idx[1:] != idx[:-1]
        new[0] = bool(has[0])
        out["gps_updated"] = new.astype(float)
        for i, axis in enumerate("xyz"):
            out[f"mag_{axis}_t"] = self.magnetometer_t[:, i]
        return out


def measure_flight(run: FlightSolution, rng: np.random.Generator, *, barometer: str = "ms5611",
                   gps: str = "cocom-generic", magnetometer: str = "lis3mdl") -> FlightReadings:
    """The flight instruments' readings over `run` (preset names or .toml paths)."""
    streams = rng.spawn(3)
    tk = run.track
    baro = Barometer.from_preset(barometer, streams[0]).measure(tk.t_s, tk.pressure_pa)
    fixes = Gps.from_preset(gps, run.trajectory.conditions.site, streams[1]).measure(
        run.trajectory.sample, float(tk.t_s[0]), float(tk.t_s[-1]))
    mag = Magnetometer.from_preset(magnetometer, streams[2]).measure(
        run.body_axes_enu, field_enu(tk.alt_msl_m))
    return FlightReadings(baro, fixes, mag)
