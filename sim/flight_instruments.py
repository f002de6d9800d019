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

from sim.flight import FlightRun, lateral_axes
from sim.model import Observation
from sim.sensors.barometer import Barometer, BaroReadings
from sim.sensors.gps import Gps, GpsReadings
from sim.sensors.magnetometer import Magnetometer, field_enu
from sim.trajectory import FlightTrack

Array = NDArray[np.float64]


def body_axes_enu(track: FlightTrack, obs: Observation) -> Array:
    """Rows: the rolling body's x, y, z axes in ENU, (n, 3, 3).

    The aeroballistic frame of the track (`sim.flight.lateral_axes`) turned by the
    model's pitch r2 (about y) and yaw r3 (about z), to first order in the angles as the
    model is linear in them, then rolled by the roll angle about the body axis.
    """
    x, y, z = lateral_axes(track)
    r2 = np.asarray(obs.pitch_rad)[:, None]
    r3 = np.asarray(obs.yaw_rad)[:, None]
    xb = x + r3 * y - r2 * z
    xb /= np.linalg.norm(xb, axis=1)[:, None]
    yn = y - np.sum(y * xb, axis=1)[:, None] * xb
    yn /= np.linalg.norm(yn, axis=1)[:, None]
    zn = np.cross(xb, yn)
    c = np.cos(obs.roll_angle_rad)[:, None]
    s = np.sin(obs.roll_angle_rad)[:, None]
    return np.stack([xb, c * yn + s * zn, -s * yn + c * zn], axis=1)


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


def measure_flight(run: FlightRun, rng: np.random.Generator, *, barometer: str = "ms5611",
                   gps: str = "cocom-generic", magnetometer: str = "lis3mdl") -> FlightReadings:
    """The flight instruments' readings over `run` (preset names or .toml paths)."""
    streams = rng.spawn(3)
    tk, obs = run.track, run.observation
    baro = Barometer.from_preset(barometer, streams[0]).measure(tk.t_s, tk.pressure_pa)
    fixes = Gps.from_preset(gps, run.trajectory.conditions.site, streams[1]).measure(
        run.trajectory.sample, float(tk.t_s[0]), float(tk.t_s[-1]))
    mag = Magnetometer.from_preset(magnetometer, streams[2]).measure(
        body_axes_enu(tk, obs), field_enu(tk.alt_msl_m))
    return FlightReadings(baro, fixes, mag)
