"""How the vehicle is launched: site, rail, wind, thrust dispersion, and their checks.

Light on purpose (no scipy): a scenario file's launch fields are checked here when the
scenario is read, with one-line errors naming the file and the field.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.errors import InputError
from sim.geodesy import LaunchSite

Array = NDArray[np.float64]

# Wallops Flight Facility, Virginia, launch area (approximate): a Nike-Tomahawk range.
DEFAULT_SITE = LaunchSite(37.8402, -75.4781, 3.0)


@dataclass(frozen=True)
class Wind:
    """Horizontal wind against altitude above MSL: linear between layers, held outside.
    One layer is a constant wind. m/s toward east and north (the direction the air
    moves to, not the meteorological 'from')."""

    altitude_m: tuple[float, ...] = (0.0,)
    east_m_s: tuple[float, ...] = (0.0,)
    north_m_s: tuple[float, ...] = (0.0,)

    def __post_init__(self) -> None:
        n = len(self.altitude_m)
        if n < 1 or len(self.east_m_s) != n or len(self.north_m_s) != n:
            raise ValueError("wind: altitude, east and north lists of one equal length")
        if any(b <= a for a, b in zip(self.altitude_m, self.altitude_m[1:], strict=False)):
            raise ValueError("wind: layer altitudes must be strictly ascending")

    @classmethod
    def constant(cls, east_m_s: float, north_m_s: float) -> Wind:
        return cls((0.0,), (float(east_m_s),), (float(north_m_s),))

    @property
    def calm(self) -> bool:
        return not any(self.east_m_s) and not any(self.north_m_s)

    def at(self, altitude_m: ArrayLike) -> tuple[Array, Array]:
        h = np.asarray(altitude_m, dtype=float)
        return (np.interp(h, self.altitude_m, self.east_m_s),
                np.interp(h, self.altitude_m, self.north_m_s))


@dataclass(frozen=True)
class LaunchConditions:
    """How the vehicle is launched. Angles in degrees (elevation above the horizon,
    azimuth clockwise from north), times in s, SI otherwise.

    `pad_hold_s` of run time passes on the pad before first ignition (so a flight
    computer sees the pad); `max_time_s` of run time ends the computation if the
    vehicle has not landed. `earth` "flat" with `gravity` "constant" is the textbook
    case of the closed-form checks; `drag` False switches the atmosphere's force off.
    """

    site: LaunchSite = field(default_factory=lambda: DEFAULT_SITE)
    elevation_deg: float = 85.0
    azimuth_deg: float = 90.0
    rail_length_m: float = 6.0
    wind: Wind = field(default_factory=Wind)
    thrust_scale: float = 1.0
    pad_hold_s: float = 0.0
    earth: Literal["spherical", "flat"] = "spherical"
    gravity: Literal["inverse-square", "constant"] = "inverse-square"
    drag: bool = True
    max_time_s: float = 1500.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.elevation_deg) and 0.0 < self.elevation_deg <= 90.0):
            raise ValueError(f"launch elevation {self.elevation_deg} deg is outside 0-90 deg")
        if not math.isfinite(self.azimuth_deg):
            raise ValueError("launch azimuth must be finite")
        for name in ("rail_length_m", "pad_hold_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {v}")
        if not (math.isfinite(self.thrust_scale) and self.thrust_scale > 0):
            raise ValueError(f"thrust_scale must be > 0, got {self.thrust_scale}")
        if not (math.isfinite(self.max_time_s) and self.max_time_s > self.pad_hold_s):
            raise ValueError("max_time_s must be after the pad hold")

    @property
    def rail_direction(self) -> Array:
        """Unit vector of the launch rail in ENU."""
        el, az = math.radians(self.elevation_deg), math.radians(self.azimuth_deg)
        return np.array([math.cos(el) * math.sin(az), math.cos(el) * math.cos(az),
                         math.sin(el)])




def _in(lo: float, hi: float, lo_open: bool = False) -> Callable[[float], bool]:
    return lambda v: math.isfinite(v) and (lo < v if lo_open else lo <= v) and v <= hi


# Scenario field -> (check, what is expected). Keep in step with Scenario's fields.
_FIELD_CHECKS: dict[str, tuple[Callable[[float], bool], str]] = {
    "launch_elevation_deg": (_in(0.0, 90.0, lo_open=True), "an elevation above 0 and up to 90 deg"),
    "launch_azimuth_deg": (_in(-360.0, 360.0), "an azimuth from -360 to 360 deg"),
    "site_latitude_deg": (_in(-90.0, 90.0), "a latitude from -90 to 90 deg"),
    "site_longitude_deg": (_in(-180.0, 360.0), "a longitude from -180 to 360 deg"),
    "site_altitude_m": (_in(-500.0, 9000.0), "a site altitude from -500 to 9000 m"),
    "rail_length_m": (_in(0.0, 1000.0), "a rail length from 0 to 1000 m"),
    "pad_hold_s": (_in(0.0, 3600.0), "a pad hold from 0 to 3600 s"),
    "thrust_scale": (_in(0.0, 10.0, lo_open=True), "a thrust scale above 0 and up to 10"),
    "wind_east_m_s": (_in(-200.0, 200.0), "a wind from -200 to 200 m/s"),
    "wind_north_m_s": (_in(-200.0, 200.0), "a wind from -200 to 200 m/s"),
}


def check_launch_fields(values: dict[str, float], origin: str) -> None:
    """Raise InputError naming `origin` and the field for an out-of-range launch field."""
    for name, (ok, expected) in _FIELD_CHECKS.items():
        if name in values and not ok(float(values[name])):
            raise InputError(f"expected {expected}, got {values[name]}", origin=origin,
                             field=name)


def conditions_from(values: dict[str, float], *, pad_hold_s: float | None = None,
                    max_time_s: float = 1500.0) -> LaunchConditions:
    """LaunchConditions from a scenario's launch fields (a dict of them, checked)."""
    return LaunchConditions(
        site=LaunchSite(values["site_latitude_deg"], values["site_longitude_deg"],
                        values["site_altitude_m"]),
        elevation_deg=values["launch_elevation_deg"],
        azimuth_deg=values["launch_azimuth_deg"],
        rail_length_m=values["rail_length_m"],
        wind=Wind.constant(values["wind_east_m_s"], values["wind_north_m_s"]),
        thrust_scale=values["thrust_scale"],
        pad_hold_s=values["pad_hold_s"] if pad_hold_s is None else pad_hold_s,
        max_time_s=max_time_s)
