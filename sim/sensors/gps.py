"""A GNSS receiver: fixes at its update rate, late by its latency, noisy, and blanked above
the export-control (COCOM) limits.

At each epoch t_k = k / rate the receiver reports the truth at t_k - latency plus white
noise (north and east with the horizontal sigma, up with the vertical one, each
velocity axis with the velocity sigma). When the truth exceeds the limits (altitude
above `altitude_limit_m`, speed above `speed_limit_m_s`; "or": either, "and": both)
there is no fix, and the fix returns `reacquisition_s` after the limits clear. Without
a fix, position and velocity are NaN and `fix_type` is 0 (the codes are MAVLink's
GPS_FIX_TYPE: 0 no fix, 3 3-D fix).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.geodesy import LaunchSite, enu_to_geodetic
from sim.sensors.flight_presets import load_flight_preset
from sim.trajectory import FlightTrack

Array = NDArray[np.float64]

FIX_NONE = 0
FIX_3D = 3


@dataclass(frozen=True)
class GpsSpec:
    """SI: m, m/s, s."""

    rate_hz: float
    horizontal_noise_m: float
    vertical_noise_m: float
    velocity_noise_m_s: float
    latency_s: float
    reacquisition_s: float
    altitude_limit_m: float
    speed_limit_m_s: float
    limit_logic: str  # "or" | "and"
    satellites: int

    @classmethod
    def from_preset(cls, name: str) -> GpsSpec:
        v = load_flight_preset(name, "gps").values
        return cls(v["rate_hz"], v["horizontal_noise"], v["vertical_noise"],
                   v["velocity_noise"], v["latency"], v["reacquisition"], v["altitude_limit"],
                   v["speed_limit"], v["limit_logic"], v["satellites"])


@dataclass(frozen=True)
class GpsFix:
    """One epoch: t_s (report time), valid, fix_type (0 or 3), lat/lon deg, alt_msl_m,
    NED velocity (m/s), ground speed and course over ground (rad from north), the
    receiver's accuracy estimates eph_m/epv_m (its noise sigmas) and satellites used."""

    t_s: float
    valid: bool
    fix_type: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_north_m_s: float
    vel_east_m_s: float
    vel_down_m_s: float
    ground_speed_m_s: float
    course_rad: float
    eph_m: float
    epv_m: float
    satellites: int


@dataclass(frozen=True)
class GpsReadings:
    """Fixes at the epochs (arrays of GpsFix's fields)."""

    t_s: Array
    valid: NDArray[np.bool_]
    lat_deg: Array
    lon_deg: Array
    alt_msl_m: Array
    vel_north_m_s: Array
    vel_east_m_s: Array
    vel_down_m_s: Array
    eph_m: float
    epv_m: float
    satellites: int

    def __len__(self) -> int:
        return int(self.t_s.size)

    def take(self, i: int) -> GpsFix:
        ok = bool(self.valid[i])
        vn, ve = float(self.vel_north_m_s[i]), float(self.vel_east_m_s[i])
        return GpsFix(float(self.t_s[i]), ok, FIX_3D if ok else FIX_NONE,
                      float(self.lat_deg[i]), float(self.lon_deg[i]), float(self.alt_msl_m[i]),
                      vn, ve, float(self.vel_down_m_s[i]), math.hypot(vn, ve),
                      math.atan2(ve, vn) % (2 * math.pi), self.eph_m, self.epv_m,
                      self.satellites if ok else 0)


class Gps:
    """A receiver drawing from `rng`; `measure` covers [t0_s, t1_s] of run time."""

    def __init__(self, spec: GpsSpec, site: LaunchSite, rng: np.random.Generator) -> None:
        self.spec, self.site, self.rng = spec, site, rng

    @classmethod
    def from_preset(cls, name: str, site: LaunchSite, rng: np.random.Generator) -> Gps:
        return cls(GpsSpec.from_preset(name), site, rng)

    def epochs(self, t0_s: float, t1_s: float) -> Array:
        """Epoch times (multiples of the update period) in [t0_s, t1_s]."""
        period = 1.0 / self.spec.rate_hz
        k0 = math.ceil(t0_s / period - 1e-9)
        k1 = math.floor(t1_s / period + 1e-9)
        return np.arange(k0, k1 + 1, dtype=float) * period

    def exceeded(self, track: FlightTrack) -> NDArray[np.bool_]:
        """Where the truth is beyond the receiver's limits."""
        s = self.spec
        high = track.alt_msl_m > s.altitude_limit_m
        fast = track.speed_m_s > s.speed_limit_m_s
        return (high | fast) if s.limit_logic == "or" else (high & fast)

    def measure(self, truth: Callable[[Array], FlightTrack], t0_s: float,
                t1_s: float) -> GpsReadings:
        """Fixes at the epochs in [t0_s, t1_s]; `truth(t)` samples the flight (e.g.
        `Trajectory.sample`)."""
        s = self.spec
        t = self.epochs(t0_s, t1_s)
        tr = truth(np.maximum(t - s.latency_s, 0.0))
        # The fix is back only once the limits have been clear for the reacquisition time.
        bad_t = np.where(self.exceeded(tr), t, -np.inf)
        last_bad = np.maximum.accumulate(bad_t) if t.size else bad_t
        valid = (t - last_bad) > s.reacquisition_s
        n = t.size
        noise = self.rng.standard_normal((6, n))
        e = tr.east_m + s.horizontal_noise_m * noise[0]
        nn = tr.north_m + s.horizontal_noise_m * noise[1]
        u = tr.up_m + s.vertical_noise_m * noise[2]
        lat, lon, alt = enu_to_geodetic(self.site, e, nn, u)
        vn = tr.vel_north_m_s + s.velocity_noise_m_s * noise[3]
        ve = tr.vel_east_m_s + s.velocity_noise_m_s * noise[4]
        vd = -tr.vel_up_m_s + s.velocity_noise_m_s * noise[5]

        def blank(x: Array) -> Array:
            return np.where(valid, x, np.nan)

        return GpsReadings(t, valid, blank(lat), blank(lon), blank(alt), blank(vn), blank(ve),
                           blank(vd), s.horizontal_noise_m, s.vertical_noise_m, s.satellites)
