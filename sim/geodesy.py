"""Where the flight is on the Earth: the launch site, local ENU axes, geodetic output, gravity.

The trajectory is integrated in the local east-north-up (ENU) frame of the launch site.
Positions convert to geodetic latitude, longitude and height above the WGS 84
ellipsoid through `pymap3d` (third-party code kept at this edge). Heights are reported
as altitude above mean sea level with the geoid undulation taken as zero (no geoid
model is shipped): the difference is tens of metres at most, the same for every sample
of a flight.

Gravity falls with the inverse square of the distance from the Earth's centre. The
Earth of the dynamics is a sphere whose radius is the Gaussian mean radius of
curvature of the ellipsoid at the site, sqrt(M N): over a sounding rocket's range
(a few hundred km) its surface stays within metres of the ellipsoid's, so the
integrator's altitude and pymap3d's agree to that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

WGS84_A_M = 6_378_137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)


@dataclass(frozen=True)
class LaunchSite:
    """A launch site: geodetic latitude and longitude (deg), altitude above MSL (m)."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.latitude_deg) and -90.0 <= self.latitude_deg <= 90.0):
            raise ValueError(f"site latitude {self.latitude_deg} deg is outside -90 to 90")
        if not (math.isfinite(self.longitude_deg) and -180.0 <= self.longitude_deg <= 360.0):
            raise ValueError(f"site longitude {self.longitude_deg} deg is outside -180 to 360")
        if not (math.isfinite(self.altitude_m) and -500.0 <= self.altitude_m <= 9000.0):
            raise ValueError(f"site altitude {self.altitude_m} m is outside -500 to 9000 m")

    @property
    def earth_radius_m(self) -> float:
        """Gaussian mean radius of curvature sqrt(M N) of the WGS 84 ellipsoid here (m)."""
        s2 = math.sin(math.radians(self.latitude_deg)) ** 2
        w = 1.0 - WGS84_E2 * s2
        n = WGS84_A_M / math.sqrt(w)
        m = WGS84_A_M * (1.0 - WGS84_E2) / w**1.5
        return math.sqrt(m * n)


def enu_to_geodetic(site: LaunchSite, east_m: ArrayLike, north_m: ArrayLike,
                    up_m: ArrayLike) -> tuple[Array, Array, Array]:
    """(latitude deg, longitude deg, altitude m MSL) of ENU positions from the site."""
    import pymap3d

    lat, lon, alt = pymap3d.enu2geodetic(np.asarray(east_m, dtype=float),
                                         np.asarray(north_m, dtype=float),
                                         np.asarray(up_m, dtype=float),
                                         site.latitude_deg, site.longitude_deg,
                                         site.altitude_m)
    return np.asarray(lat, float), np.asarray(lon, float), np.asarray(alt, float)


def geodetic_to_enu(site: LaunchSite, latitude_deg: ArrayLike, longitude_deg: ArrayLike,
                    altitude_m: ArrayLike) -> tuple[Array, Array, Array]:
    """ENU position (m) from the site of geodetic points: the inverse of `enu_to_geodetic`."""
    import pymap3d

    e, n, u = pymap3d.geodetic2enu(np.asarray(latitude_deg, dtype=float),
                                   np.asarray(longitude_deg, dtype=float),
                                   np.asarray(altitude_m, dtype=float),
                                   site.latitude_deg, site.longitude_deg, site.altitude_m)
    return np.asarray(e, float), np.asarray(n, float), np.asarray(u, float)


def enu_to_ned(v_enu: Array) -> Array:
    """(n, 3) ENU vectors as NED vectors (the MAVLink convention)."""
    v = np.asarray(v_enu, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)
